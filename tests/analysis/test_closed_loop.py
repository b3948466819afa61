"""Closed-loop diagnostics: the env's zero-order hold and observations, reproduced exactly."""

import gymnasium as gym
import numpy as np
import pytest

import dwo_env  # noqa: F401  (registers DoubleWell-v0)
from dwo_env import OscillatorParams
from dwo_env.dynamics import physics_record, rk4_step
from analysis.lyapunov import max_lyapunov, max_lyapunov_batch
from analysis.poincare import orbit, poincare_section
from dwo_env.policies import as_policy, from_callable, from_sb3, zero_policy

PAPER = OscillatorParams()
LINEAR = OscillatorParams(alpha=0.1, p=1.0, q=2.5, delta=1.0, gamma=0.0, mu=0.05, omega=1.1)


def feedback(obs):
    """A nonlinear feedback that uses the delayed state and saturates part of the time."""
    o = np.asarray(obs, dtype=np.float64)
    return (-3.0 * o[:, 1:2] + 2.0 * np.sin(3 * o[:, 0:1]) - 0.5 * (o[:, 0:1] - o[:, 4:5])).astype(np.float32)


@pytest.mark.parametrize("task", ["suppress", "jump"])
def test_zero_policy_equals_open_loop_exactly(task):
    P = PAPER.replace(mu=0.24)
    a = max_lyapunov(P, 0.45, 0.1, 20, 60, d0=1e-8)
    b, info = max_lyapunov(P, 0.45, 0.1, 20, 60, d0=1e-8, policy=zero_policy, task=task,
                           return_info=True)
    assert a == b
    assert info["u_rms"] == 0.0 and info["saturation"] == 0.0
    x0 = np.linspace(-1, 1, 6)
    bo = max_lyapunov_batch(P, x0, 0.1, 10, 30, d0=1e-8, seed=3)
    bc = max_lyapunov_batch(P, x0, 0.1, 10, 30, d0=1e-8, seed=3, policy=zero_policy)
    assert np.array_equal(bo.lam, bc.lam)
    assert np.array_equal(bo.history, bc.history)
    assert np.array_equal(bo.x_max, bc.x_max)


def _env_rollout(mu, n_steps, policy, task="suppress", **kw):
    env = gym.make("DoubleWell-v0", task=task, mu=mu, max_periods=1000, max_episode_steps=20000, **kw)
    opts = {"x0": 0.45, "v0": 0.1}
    if task == "jump":
        opts["target_well"] = -1
    obs, info = env.reset(options=opts)
    xs, vs, us, obss = [info["x"]], [info["v"]], [], [obs]
    for _ in range(n_steps):
        obs, _, term, _, info = env.step(policy(obs[None])[0])
        assert not term
        xs.append(info["x"])
        vs.append(info["v"])
        us.append(info["u"])
        obss.append(obs)
    env.close()
    return np.array(xs), np.array(vs), np.array(us), np.array(obss)


def test_first_period_is_the_env_step_kernel_bitwise():
    """The diagnostics run the env's step kernel: until the first period end (where they
    re-anchor the forcing phase) their trajectory, forces and observations are the env's bit
    for bit. (The RK4 step is T/steps_per_period there and dt/substeps in the env: the same
    float when substeps is a power of two, 8 here; with 10 they may differ in the last bit.)"""
    seen = []

    def pol(obs):
        seen.append(np.array(obs, copy=True))
        return feedback(obs)

    xs, vs, us, env_obs = _env_rollout(0.24, 20, from_callable(feedback), substeps=8)
    o = orbit(PAPER.replace(mu=0.24), 0.45, 0.1, 0, 1, steps_per_period=160, every=8,
              policy=from_callable(pol))
    assert np.array_equal(o.x, xs) and np.array_equal(o.v, vs)
    assert np.array_equal(o.u[:-1], us)
    assert np.array_equal(np.concatenate(seen), env_obs[:20])
    assert np.any(np.abs(us) == 0.1)  # the policy saturates: clipping is exercised


@pytest.mark.parametrize("mu,periods", [(0.24, 5), (0.05, 60)])
def test_closed_loop_trajectory_matches_the_env(mu, periods):
    # after the first period the phase conventions differ by rounding (~1e-15: the diagnostics
    # re-anchor the phase at every period end, the env rotates on), amplified by chaos, so a
    # short horizon; regular: a long one
    pol = from_callable(feedback)
    xs, vs, us, _ = _env_rollout(mu, periods * 20, pol)
    o = orbit(PAPER.replace(mu=mu), 0.45, 0.1, 0, periods, every=10, policy=pol)
    assert np.max(np.abs(o.x - xs)) < 1e-12
    assert np.max(np.abs(o.v - vs)) < 1e-12
    assert np.array_equal(o.u[:-1], us)
    assert np.any(np.abs(us) == 0.1)  # the policy saturates: clipping is exercised


def test_diagnostics_do_not_stop_a_trajectory_that_leaves_the_box():
    """The env ends an episode out of its box; the diagnostics (terminate = 0) integrate on,
    exactly as the open-loop lanes do with u = 0."""
    P = PAPER.replace(mu=0.24)
    opts = {"x_bound": 0.5, "v_bound": 0.5}
    closed = poincare_section(P, 1.2, 0.0, 0, 30, policy=zero_policy, task_options=opts)
    open_ = poincare_section(P, 1.2, 0.0, 0, 30)
    assert np.max(np.abs(closed.x)) > 0.5  # outside the observation box
    assert np.array_equal(closed.x, open_.x) and np.array_equal(closed.v, open_.v)


def test_jump_task_observations_match_the_env():
    seen = []

    def pol(obs):
        seen.append(np.array(obs, copy=True))
        return feedback(np.column_stack([obs[:, :4], obs[:, :1]]))  # ignore the target column

    P = PAPER.replace(mu=0.05)
    opts = {"target_well": -1, "command_periods": 1.0}
    _, _, _, env_obs = _env_rollout(0.05, 60, from_callable(lambda o: pol(o)), task="jump",
                                    command_periods=1.0)
    seen.clear()
    orbit(P, 0.45, 0.1, 0, 3, policy=pol, task="jump", task_options=opts)
    mine = np.concatenate(seen)
    assert mine.dtype == np.float32 and mine.shape == (60, 5)
    assert np.array_equal(mine[:, 4], env_obs[:60, 4])  # the target flips every period
    assert set(np.unique(mine[:, 4])) == {-1.0, 1.0}
    assert np.max(np.abs(mine[:, :4] - env_obs[:60, :4])) < 1e-6


def _zoh_exponent(P, gain, u_max=0.1, m=20, nsub=10):
    """Exact closed-loop exponent of a = -gain*v for the linear oscillator under ZOH + RK4."""
    A0 = physics_record(P.replace(mu=0.0))
    h = P.period / (m * nsub)

    def step(z, u):
        x, v = z
        for _ in range(nsub):
            x, v = rk4_step(0.0, x, v, u, h, A0)
        return np.array([x, v])

    A = np.column_stack([step(np.array([1.0, 0.0]), 0.0), step(np.array([0.0, 1.0]), 0.0)])
    B = step(np.zeros(2), 1.0)
    M = A - u_max * gain * np.outer(B, [0.0, 1.0])
    return np.log(np.max(np.abs(np.linalg.eigvals(M)))) * m / P.period


def test_linear_feedback_exponent_and_the_float32_d0_default():
    gain = 3.0
    pol = from_callable(lambda o: (-gain * o[:, 1:2]).astype(np.float32))
    exact = _zoh_exponent(LINEAR, gain)
    assert exact == pytest.approx(-(0.1 + 0.1 * gain) / 2, abs=0.01)  # ~ -(alpha + K u_max)/2
    lam = max_lyapunov(LINEAR, 0.3, 0.0, 20, 300, policy=pol)  # default d0 = 1e-4
    assert abs(lam - exact) < 1e-4
    # why the default is not 1e-8: float32 observations cannot resolve the perturbation
    lam_tiny = max_lyapunov(LINEAR, 0.3, 0.0, 20, 300, policy=pol, d0=1e-8)
    assert abs(lam_tiny - exact) > 1e-3


def test_rms_force_and_saturation():
    P = PAPER.replace(mu=0.24)
    bang = from_callable(lambda o: np.where(o[:, 1:2] > 0, -2.0, 2.0).astype(np.float32))
    b = max_lyapunov_batch(P, [0.45, -0.3], 0.1, 5, 20, policy=bang)
    assert np.allclose(b.u_rms, 0.1) and np.allclose(b.u_abs_max, 0.1)
    assert np.all(b.saturation == 1.0) and np.all(b.clipped == 1.0) and np.all(b.saturated)
    half = from_callable(lambda o: np.full((o.shape[0], 1), 0.5, np.float32))
    lam, info = max_lyapunov(P, 0.45, 0.1, 5, 20, policy=half, u_max=0.2, return_info=True)
    assert info["u_rms"] == pytest.approx(0.1) and info["saturation"] == 0.0 and not info["saturated"]


def test_policy_called_once_per_control_step_with_all_rows():
    calls = []

    def pol(obs):
        calls.append(obs.shape)
        return np.zeros((obs.shape[0], 1), np.float32)

    max_lyapunov_batch(PAPER, np.zeros(32), 0.1, 1, 2, policy=pol)
    assert len(calls) == 3 * 20 and set(calls) == {(64, 6)}


class _FakeModel:
    """Duck-typed SB3 model: predict(obs, deterministic) -> (actions, state)."""

    def __init__(self):
        self.kw = []

    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        self.kw.append(deterministic)
        return feedback(obs), None


def test_sb3_adapter_and_as_policy():
    m = _FakeModel()
    a = max_lyapunov(PAPER.replace(mu=0.05), 0.45, 0.1, 2, 4, policy=from_sb3(m))
    b = max_lyapunov(PAPER.replace(mu=0.05), 0.45, 0.1, 2, 4, policy=m)  # as_policy picks predict
    assert a == b and all(m.kw)
    assert as_policy(None) is None
    with pytest.raises(ValueError, match="policy"):
        as_policy(42)


def test_real_sb3_model():
    """A real SB3 model acts in the closed loop exactly as its deterministic ``predict``: the
    same lambda_1 bit for bit as an explicit callable, a force that is not zero, and the section
    of the env's own rollout under the same model."""
    sb3 = pytest.importorskip("stable_baselines3")
    env = gym.make("DoubleWell-v0", mu=0.24)
    model = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=64, seed=0, device="cpu")
    P = PAPER.replace(mu=0.24)
    b = max_lyapunov_batch(P, np.linspace(-1, 1, 4), 0.1, 2, 5, policy=from_sb3(model), seed=1)
    ref = max_lyapunov_batch(P, np.linspace(-1, 1, 4), 0.1, 2, 5, seed=1,
                             policy=lambda o: model.predict(o, deterministic=True)[0])
    assert b.closed_loop and np.array_equal(b.lam, ref.lam) and np.all(np.isfinite(b.lam))
    assert np.all(b.u_rms > 0)  # the untrained model's actions are not zero: it acts
    xs, _ = poincare_section(P, 0.45, 0.1, 1, 3, policy=model)
    env.close()
    pol = lambda o: model.predict(o, deterministic=True)[0]  # noqa: E731
    ex, _, _, _ = _env_rollout(0.24, 4 * 20, pol)
    # the section samples x at t = T, 2T, 3T (the first at the end of the 1-period transient)
    np.testing.assert_allclose(xs, ex[20:61:20], rtol=0, atol=1e-9)


def test_a_stabilising_feedback_turns_the_chaotic_exponent_negative():
    """At the paper's chaotic case (mu = 0.24) the open-loop lambda_1 is positive from every
    start; velocity feedback u = u_max*clip(-2 v) (u_max = 0.2) adds damping and makes it negative."""
    x0 = np.linspace(-1, 1, 3)
    P = PAPER.replace(mu=0.24)
    open_ = max_lyapunov_batch(P, x0, 0.1, 30, 100, seed=1)
    closed = max_lyapunov_batch(P, x0, 0.1, 30, 100, seed=1, u_max=0.2,
                                policy=lambda o: (-2.0 * o[:, 1:2]).astype(np.float32))
    assert np.all(open_.lam > 0.05), open_.lam
    assert np.all(closed.lam < -0.1), closed.lam
    assert np.all(closed.u_rms > 0.01) and np.all(closed.u_abs_max <= 0.2 + 1e-12)


@pytest.mark.parametrize("bad,match", [
    (lambda o: np.zeros((o.shape[0], 2)), "shape"),
    (lambda o: np.full((o.shape[0], 1), np.nan), "non-finite"),
])
def test_bad_policy_output(bad, match):
    with pytest.raises(ValueError, match=match):
        max_lyapunov(PAPER, 0.45, 0.1, 1, 1, policy=bad)


@pytest.mark.parametrize("kw,match", [
    ({"steps_per_period": 210}, "steps_per_period"), ({"u_max": -1.0}, "u_max"),
    ({"task": "dance"}, "task"), ({"control_steps_per_period": 0}, "control_steps_per_period"),
    ({"task_options": {"target_well": 2}}, "target_well"), ({"task_options": {"foo": 1}}, "foo"),
    ({"task_options": {"target_well": True}}, "target_well"),  # refused as the env's reset option
])
def test_bad_closed_loop_settings(kw, match):
    with pytest.raises(ValueError, match=match):
        max_lyapunov(PAPER, 0.45, 0.1, 1, 1, policy=zero_policy, **kw)


def test_closed_loop_settings_are_the_env_settings():
    # one settings concept: the env's EnvSettings, validated by make_settings; the first
    # commanded well is separate (the env's reset option), and a map's fingerprint keeps its keys
    import dataclasses

    from analysis.control import closed_loop_settings, settings_record
    from dwo_env.settings import EnvSettings, make_settings

    st, target = closed_loop_settings(40, 0.05, "jump", {"target_well": -1, "command_periods": 3})
    assert isinstance(st, EnvSettings) and target == -1.0
    env = make_settings(task="jump", u_max=0.05, control_steps_per_period=40, command_periods=3,
                        init_x=0.0, init_v=0.0)
    assert dataclasses.asdict(st) == dataclasses.asdict(env)
    assert st.command_steps == 120
    rec = settings_record(st, target)
    assert list(rec) == ["control_steps_per_period", "u_max", "task", "target_well",
                         "command_periods", "x_bound", "v_bound"]
    assert rec == {"control_steps_per_period": 40, "u_max": 0.05, "task": "jump", "target_well": -1.0,
                   "command_periods": 3.0, "x_bound": 10.0, "v_bound": 10.0}
    assert closed_loop_settings()[1] == 1.0


# ------------------------------------------------- closed_loop_rollout: the evaluation's one pass
def _vector_rollout(kw, n, periods, seed, pol):
    from agents.rollout import rollout

    return rollout(pol, kw, n_envs=n, periods=periods, seed=seed)


@pytest.mark.parametrize("kw, pol", [
    ({"task": "suppress", "mu": 0.24}, lambda o: (-2.0 * o[:, 1:2] + 0.3 * o[:, 4:5]).astype(np.float32)),
    ({"task": "suppress", "mu": 0.3, "u_max": 0.2, "x_bound": 5.0},
     lambda o: (1.5 * np.tanh(3.0 * (o[:, 0:1] - o[:, 4:5]))).astype(np.float32)),
    ({"task": "jump", "mu": 0.05, "u_max": 0.1, "command_periods": 4},
     lambda o: np.clip(o[:, 4:5] - o[:, 0:1] - o[:, 1:2], -1, 1).astype(np.float64)),
])
def test_closed_loop_rollout_is_the_envs_rollout_bitwise(kw, pol):
    # the references of the one-pass evaluation run are the env's own trajectory: every field
    # that an env rollout records, bitwise, for a feedback that saturates, a smooth one with
    # another force bound and observation box (the default physics: the non-smooth damping p =
    # 0.5) and the jump task's command flips (with a policy returning float64, which the env's
    # float32 action space rounds)
    from analysis.lyapunov import closed_loop_rollout
    from dwo_env.settings import make_settings

    n, periods = 5, 60
    ref = _vector_rollout(kw, n, periods, 3, from_callable(pol))
    assert not ref["terminated"].any()
    tw = ref["target"][0] if kw["task"] == "jump" else 1.0
    one = closed_loop_rollout(make_settings(**kw), ref["x"][0], ref["v"][0], from_callable(pol),
                              periods=periods, transient=10, lyapunov=kw["task"] == "suppress",
                              target_well=tw, seed=3)
    fields = ["t", "x", "v", "u", "saturated", "reward", "energy", "well"]
    fields += ["target"] if kw["task"] == "jump" else []
    for k in fields:
        np.testing.assert_array_equal(one[k], ref[k], err_msg=k)
    assert not one["left_box"].any()
    if kw["task"] == "jump":
        assert np.isnan(one["lambda1"]).all() and (np.diff(one["target"], axis=0) != 0).any()
    else:
        assert np.isfinite(one["lambda1"]).all() and ref["saturated"].any()


def test_closed_loop_rollout_exponent_of_a_linear_feedback():
    # lambda_1 along the env's trajectory: the exact exponent of the zero-order-hold linear
    # closed loop, as the diagnostics' own run measures it
    from analysis.lyapunov import closed_loop_rollout
    from dwo_env.settings import make_settings
    from dwo_env.params import FIELDS

    gain = 3.0
    pol = from_callable(lambda o: (-gain * o[:, 1:2]).astype(np.float32))
    exact = _zoh_exponent(LINEAR, gain)
    st = make_settings(task="suppress", **{f: getattr(LINEAR, f) for f in FIELDS})
    one = closed_loop_rollout(st, [0.3, -0.2], [0.0, 0.1], pol, periods=320, transient=20)
    assert np.all(np.abs(one["lambda1"] - exact) < 1e-4)


def test_closed_loop_rollout_flags_a_start_that_leaves_the_box_and_checks_its_input():
    from analysis.lyapunov import closed_loop_rollout
    from dwo_env.settings import make_settings

    st = make_settings(task="suppress", mu=0.24, x_bound=0.9, init_x=0.5, init_v=0.5)
    one = closed_loop_rollout(st, [0.0, 0.5], [0.0, 0.0], zero_policy, periods=60, transient=10,
                              lyapunov=False)
    left = (np.abs(one["x"]) > 0.9).any(0)
    assert left.any() and np.array_equal(one["left_box"], left)
    assert np.isnan(one["lambda1"]).all()
    with pytest.raises(TypeError, match="settings"):
        closed_loop_rollout({"task": "suppress"}, [0.0], [0.0], zero_policy, periods=60)
    with pytest.raises(ValueError, match="periods"):
        closed_loop_rollout(st, [0.0], [0.0], zero_policy, periods=60.5)
    with pytest.raises(ValueError, match="policy"):
        closed_loop_rollout(st, [0.0], [0.0], None, periods=60)
    for bad in (0.5, True):  # True is refused as the env's reset option and the diagnostics refuse it
        with pytest.raises(ValueError, match="target_well"):
            closed_loop_rollout(make_settings(task="jump"), [0.0], [0.0], zero_policy, periods=60,
                                target_well=bad, lyapunov=False)
    with pytest.raises(ValueError, match=r"length len\(x0s\)=2"):  # one per start, or one for all
        closed_loop_rollout(make_settings(task="jump"), [0.0, 0.1], [0.0, 0.0], zero_policy, periods=60,
                            target_well=[1.0, -1.0, 1.0], lyapunov=False)
