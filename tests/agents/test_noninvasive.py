"""The non-invasive agent's pieces: locks on the UPOs, the approach reward, the lock spec."""

import numpy as np
import pytest

from agents.controllers import OGYLock
from agents.noninvasive import LockedApproach, lock_spec, locks_from_spec, tuned_ogy, upo_locks
from analysis.periodic_orbits import find_periodic_orbits
from dwo_env import OscillatorParams
from dwo_env.vector_env import make_sb3_vec_env

P = OscillatorParams()


@pytest.fixture(scope="module")
def locks():
    return upo_locks(P, 0.1, radius=0.1, orbits=find_periodic_orbits(P, 2, grid=6))


def test_locks_cover_the_unstable_orbits_least_unstable_first(locks):
    mods = [abs(o.orbit.multipliers[0]) for o in locks]
    assert all(m > 1 for m in mods) and mods == sorted(mods)
    assert {o.orbit.period for o in locks} == {1, 2}


def test_lock_spec_round_trip(locks):
    rebuilt = locks_from_spec(P, 0.1, lock_spec(locks))
    for a, b in zip(locks, rebuilt):
        np.testing.assert_allclose(b.orbit.points, a.orbit.points, atol=1e-9)
        np.testing.assert_allclose(b.K, a.K, rtol=1e-5, atol=1e-8)


def test_locked_approach_reward_is_effort_plus_time(locks):
    """Far from every orbit with action a: r = -(u_max a)^2 dt / scale - w dt/T; the lock's force
    replaces the action inside a neighbourhood."""
    base = make_sb3_vec_env(4, seed=3, task="suppress", mu=0.24, max_episode_steps=100)
    env = LockedApproach(base, locks, effort_scale=1e-3, time_weight=0.1)
    obs = env.reset()
    lock = OGYLock(None, locks)
    a = np.full((4, 1), 0.5, np.float32)
    for _ in range(5):
        u_lock, near_before = lock.lock_force(obs)
        obs_new, r, done, infos = env.step(a)
        _, near_after = lock.lock_force(obs_new)
        u = np.where(near_before, u_lock, 0.05)
        expected = -(u ** 2) * base.venv.dt / 1e-3 - 0.1 * base.venv.dt / P.period * (~near_after)
        np.testing.assert_allclose(r, expected, rtol=1e-5)
        obs = obs_new


def test_tuned_ogy_settings_load():
    single = tuned_ogy(P, 0.1, "single")
    assert not single.orbit.stable and np.abs(single.closed_loop_multipliers()).max() < 1
    with pytest.raises(ValueError, match="which"):
        tuned_ogy(P, 0.1, "best")


def test_shipped_noninvasive_agent_loads_as_a_lock_over_the_network():
    from agents import pretrained

    agent = pretrained.load("suppress_noninvasive")
    card = pretrained.card("suppress_noninvasive")
    assert isinstance(agent, OGYLock) and len(agent.locks) == len(card["locks"])
    assert card["evaluation"]["metrics"]["captured"] >= 0.95
    # on a lock's orbit the force is the lock's (~0); far from every orbit it is the network's
    lock = agent.locks[0]
    on = np.array([[*lock.ref[0], 1.0, 0.0, 0.0, 0.0]], np.float32)
    a, _ = agent.predict(on[0])
    assert abs(float(a[0])) * agent.u_max < 1e-5
    far = np.array([[1.2, 1.5, 1.0, 0.0, 0.0, 0.0]], np.float32)
    u_net = float(np.clip(agent.policy(far)[0, 0], -1, 1))
    a, _ = agent.predict(far[0])
    assert float(a[0]) == pytest.approx(u_net, abs=1e-6)


def test_approach_trains_with_the_shipped_cards_ppo_settings():
    # `python -m agents.noninvasive` (the card's retrain line) must use the card's PPO settings,
    # whatever the suppress entry of ppo.yml says (issue 19 retuned that entry for the suppress task)
    from agents import pretrained
    from agents.noninvasive import APPROACH_PPO

    card = pretrained.card("suppress_noninvasive")["hyperparams"]
    assert dict(APPROACH_PPO, policy_kwargs=card["policy_kwargs"]) == card
