"""Domain randomization (``randomize``) and parameter observations (``observe_params``)."""

import numpy as np
import pytest

from dwo_env.env import DoubleWellEnv
from dwo_env.vector_env import DoubleWellVectorEnv

RAND = {"mu": (0.2, 0.36), "p": (0.5, 1.0), "q": (2.5, 4.0)}


@pytest.mark.parametrize("task", ["suppress", "jump"])
@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_vector_matches_single_envs_bitwise(task, mode):
    kw = dict(task=task, randomize=RAND, observe_params=("mu", "p", "q"), max_periods=4)
    N = 3
    venv = DoubleWellVectorEnv(N, autoreset_mode=mode, **kw)
    envs = [DoubleWellEnv(**kw) for _ in range(N)]
    ov, iv = venv.reset(seed=11)
    for i, e in enumerate(envs):
        o, info = e.reset(seed=11 + i)
        assert np.array_equal(o, ov[i])
        assert info["mu_c"] == iv["mu_c"][i]
    rng = np.random.default_rng(0)
    done = np.zeros(N, bool)
    n_resets = 0
    for k in range(300):
        a = rng.uniform(-1.2, 1.2, (N, 1)).astype(np.float32)
        ov, rv, tv, trv, iv = venv.step(a)
        for i, e in enumerate(envs):
            if mode == "next_step" and done[i]:
                o, info = e.reset()
                n_resets += 1
                done[i] = False
                assert rv[i] == 0.0
            else:
                o, r, t, tr, info = e.step(a[i])
                assert r == rv[i] and t == tv[i] and tr == trv[i]
                if mode == "same_step" and (t or tr):
                    assert np.array_equal(o, iv["final_obs"][i])
                    assert info["mu_c"] == iv["final_info"]["mu_c"][i]
                    o, info = e.reset()
                    n_resets += 1
                done[i] = t or tr
            assert np.array_equal(o, ov[i]), (k, i)
            assert info["mu_c"] == iv["mu_c"][i]
            assert info["x"] == iv["x"][i]
    assert n_resets >= N  # several episodes, each with its own draw


def test_draws_in_ranges_reproducible_and_observed():
    env = DoubleWellEnv(task="suppress", randomize=RAND, observe_params=["q", "mu", "p"])
    seen = []
    for s in range(20):
        obs, info = env.reset(seed=s)
        P = env.params
        lo, hi = zip(*(RAND[k] for k in ("p", "q", "mu")))
        assert np.all(np.array([P.p, P.q, P.mu]) >= lo) and np.all(np.array([P.p, P.q, P.mu]) <= hi)
        assert P.gamma == P.q  # gamma not given: it follows q as in OscillatorParams
        # observed columns in FIELDS order (p, q, mu), float32 of the drawn values
        assert np.array_equal(obs[6:], np.array([P.p, P.q, P.mu], dtype=np.float32))
        assert env.observation_space.contains(obs)
        assert info["mu_c"] == pytest.approx(__import__("dwo_env.melnikov", fromlist=["x"]).critical_amplitude(P))
        seen.append(P.mu)
    assert len(set(seen)) == 20
    env2 = DoubleWellEnv(task="suppress", randomize=RAND, observe_params=("mu", "p", "q"))
    env2.reset(seed=19)
    assert env2.params == env.params
    env3 = DoubleWellEnv(task="suppress", randomize={"q": (3.0, 4.0)}, gamma=2.5)
    env3.reset(seed=0)
    assert env3.params.gamma == 2.5 and 3.0 <= env3.params.q <= 4.0


def test_randomized_episode_equals_fixed_env_with_its_draw():
    rnd = DoubleWellEnv(task="jump", randomize=RAND)
    o1, _ = rnd.reset(seed=5)
    P = rnd.params
    fixed = DoubleWellEnv(task="jump", alpha=P.alpha, p=P.p, q=P.q, delta=P.delta, gamma=P.gamma,
                          mu=P.mu, omega=P.omega)
    o2, _ = fixed.reset(seed=5)
    assert np.array_equal(o1, o2)
    for k in range(200):
        a = np.array([np.sin(0.1 * k)], np.float32)
        r1 = rnd.step(a)
        r2 = fixed.step(a)
        assert np.array_equal(r1[0], r2[0]) and r1[1] == r2[1]


def test_observe_fixed_params_and_space():
    env = DoubleWellEnv(task="jump", observe_params="mu", mu=0.07)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (6,) and obs[5] == np.float32(0.07)
    assert env.observation_space.low[5] == env.observation_space.high[5] == np.float32(0.07)
    obs, *_ = env.step(np.zeros(1, np.float32))
    assert obs[5] == np.float32(0.07)
    assert np.array_equal(DoubleWellEnv(task="jump", mu=0.07).reset(seed=3)[0],
                          DoubleWellEnv(task="jump", mu=0.07, observe_params="mu").reset(seed=3)[0][:5])


@pytest.mark.parametrize("kw, match", [
    ({"randomize": {"omega": (1.0, 1.2)}}, "omega"),
    ({"randomize": {"mu": (0.3, 0.2)}}, "low <= high"),
    ({"randomize": {"q": (1.5, 3.0)}}, "double well"),
    ({"randomize": {"alpha": (-1.0, 0.1)}}, "alpha"),
    ({"randomize": {"mu": (0.1, float("nan"))}}, "finite"),
    ({"observe_params": ("mu", "zeta")}, "zeta"),
])
def test_bad_randomize_arguments(kw, match):
    with pytest.raises(ValueError, match=match):
        DoubleWellEnv(task="suppress", **kw)
    with pytest.raises(ValueError, match=match):
        DoubleWellVectorEnv(2, task="suppress", **kw)


@pytest.mark.parametrize("kw, match", [
    ({"randomize": {"mu": 0.3}}, "pair"),
    ({"randomize": [("mu", 0.1, 0.2)]}, "dict"),
    ({"randomize": {"mu": (True, 0.3)}}, "must be a real number"),
])
def test_randomize_of_the_wrong_type(kw, match):
    with pytest.raises(TypeError, match=match):
        DoubleWellEnv(task="suppress", **kw)
    with pytest.raises(TypeError, match=match):
        DoubleWellVectorEnv(2, task="suppress", **kw)
