import gymnasium as gym
import numpy as np
import pytest

from agents import controllers as C
from agents.evaluate import command_stats, evaluate, wilson_interval
from dwo_env import OscillatorParams


def test_zero_policy_evaluation_is_one_env_pass_with_the_open_loop_exponent():
    from agents.rollout import rollout
    from analysis.lyapunov import closed_loop_rollout, max_lyapunov_batch
    from analysis.zero_one import zero_one_test
    from dwo_env.settings import make_settings

    kw = {"mu": 0.24}
    res = evaluate(C.ZeroControl(0.1), "suppress", env_kwargs=kw, n=4, periods=80, transient=20, seed=7,
                   keep_traces=4)
    P = OscillatorParams(mu=0.24)
    venv = gym.make_vec("DoubleWell-v0", num_envs=4, vectorization_mode="vector_entry_point", **kw)
    _, info = venv.reset(seed=7)
    # one pass: the metrics' trajectory is the env's own rollout from the env's starts, bitwise
    ref = rollout(C.ZeroControl(0.1), {"task": "suppress", **kw}, n_envs=4, periods=80, seed=7)
    for k in ("t", "x", "v", "u"):
        np.testing.assert_array_equal(res.traces[k], ref[k], err_msg=k)
    np.testing.assert_array_equal(res.per_ic["return"], ref["reward"][1:].sum(0))
    strobe = ref["x"][20 * 20::20]
    np.testing.assert_array_equal(res.per_ic["K"], [zero_one_test(strobe[:, i], seed=7, tol=1e-6) for i in range(4)])
    # lambda1 is the companion's along that same run (same seed: same perturbation directions)
    one = closed_loop_rollout(make_settings(task="suppress", **kw), info["x"], info["v"], C.ZeroControl(0.1),
                              periods=80, transient=20, seed=7)
    np.testing.assert_array_equal(res.per_ic["lambda1"], one["lambda1"])
    # ... and the chaotic open loop's exponent (the diagnostics re-anchor the forcing phase every
    # period, the env rotates on: a 1e-15 difference that chaos amplifies, so the estimates of
    # 60 periods agree statistically, not bitwise)
    lb_open = max_lyapunov_batch(P, info["x"], info["v"], 20, 60, seed=7, d0=1e-4)
    assert np.all(res.per_ic["lambda1"] > 0.05) and np.all(lb_open.lam > 0.05)
    assert abs(res.per_ic["lambda1"].mean() - lb_open.lam.mean()) < 0.03
    from dwo_env import simulate

    t, x, v = simulate(P, info["x"][0], info["v"][0], 80 * P.period, P.period / 200)
    K = zero_one_test(x[20 * 200::200], seed=7, tol=1e-6)
    # the env advances the forcing phase by rotation, simulate() by cos(omega t): a 1e-15
    # difference that chaos amplifies over 80 periods, so K agrees statistically, not bitwise
    assert K > 0.9 and res.per_ic["K"][0] == pytest.approx(K, abs=0.03)
    assert res.metrics["u_rms"] == 0.0 and res.metrics["regular"] == 0.0


def test_evaluation_metrics_are_the_env_rollouts_and_fractional_horizons_are_refused():
    from agents.rollout import rollout

    ctrl = C.OGYLock(None, C.tuned_ogy(OscillatorParams(mu=0.24), 0.1, "all_upos").locks)
    res = evaluate(ctrl, "suppress", env_kwargs={"mu": 0.24}, n=6, periods=120, transient=20, seed=11)
    ref = rollout(ctrl, {"task": "suppress", "mu": 0.24}, n_envs=6, periods=120, seed=11)
    u = ref["u"][1:]
    np.testing.assert_array_equal(res.per_ic["u_rms"], np.sqrt((u ** 2).mean(0)))
    np.testing.assert_array_equal(res.per_ic["effort"], (u ** 2).sum(0) * ref["dt"])
    np.testing.assert_array_equal(res.per_ic["in_target"], (ref["energy"][1:] < 0).mean(0))
    from agents.evaluate import capture_times

    np.testing.assert_array_equal(res.per_ic["capture_time"], capture_times(ref["x"], ref["v"], u, 20))
    assert not res.per_ic["left_box"].any()
    with pytest.raises(ValueError, match="whole number"):
        evaluate(C.ZeroControl(0.1), "suppress", n=2, periods=80.5, transient=20)


def test_command_stats_counts_switches():
    spp, cmd = 4, 8
    steps = 16
    # env 0 switches 2 steps after each command, env 1 never moves (stays in the +1 well)
    target = np.array([[1] * 8 + [-1] * 9, [-1] * 8 + [1] * 9]).T.astype(float)
    x = np.ones((steps + 1, 2))
    x[:, 0] = -1.0
    x[2:9, 0] = 1.0
    x[9:10, 0] = 1.0
    x[10:, 0] = -1.0
    E = -np.ones_like(x)
    cs = command_stats(x, E, target, spp, cmd, within_periods=1.0, u=np.ones((steps, 2)), dt=0.5)
    # env 0: both commands are switches, met after 2 steps (0.5 periods); env 1: first is a
    # switch never met, second is trivial
    assert cs["commands"] == 3 and cs["met"] == 2 and cs["n_trivial"] == 1
    assert cs["reached"] == 2
    # entered within the window but left again before the command's end: reached, not met
    x_left = x.copy()
    x_left[6, 0] = -1.0
    cs_left = command_stats(x_left, E, target, spp, cmd, within_periods=1.0)
    assert cs_left["reached"] == 2 and cs_left["met"] == 1
    np.testing.assert_allclose(cs["switch_times"], [0.5, 0.5])
    np.testing.assert_allclose(cs["switch_efforts"], [1.0, 1.0])


def test_wilson_interval():
    lo, hi = wilson_interval(32, 32)
    assert hi == 1.0 and 0.85 < lo < 0.9
    assert all(np.isnan(wilson_interval(0, 0)))
    lo, hi = wilson_interval(16, 32)
    assert lo < 0.5 < hi and hi - lo < 0.4


def test_evaluate_bad_input():
    with pytest.raises(ValueError, match="periods"):
        evaluate(C.ZeroControl(0.1), "suppress", periods=40, transient=10, n=2)
    with pytest.raises(ValueError, match="task"):
        evaluate(C.ZeroControl(0.1), "hover", n=2)


def test_pretrained_agents_load_with_their_kwargs():
    from agents import pretrained

    assert set(pretrained.available()) >= {"suppress", "jump"}
    for name in pretrained.available():
        task = pretrained.card(name)["task"]
        model = pretrained.load(name)
        kw = pretrained.env_kwargs(name)
        env = gym.make("DoubleWell-v0", **kw)
        obs, info = env.reset(seed=0)
        assert obs.shape == model.observation_space.shape
        a, _ = model.predict(obs, deterministic=True)
        assert env.action_space.contains(a.astype(np.float32))
        _, _, _, _, info = env.step(a)
        if task == "jump":
            assert info["target_well"] in (-1, 1) and info["well"] in (-1, 0, 1)
    with pytest.raises(ValueError, match="no pretrained"):
        pretrained.card("hover")


def test_observed_parameters_reach_the_policy_in_rollout_and_diagnostics():
    """A policy reading the observed mu column scores exactly as one with mu built in."""
    import numpy as np

    from agents.evaluate import evaluate

    mu = 0.24

    def with_ctx(obs):
        assert obs.shape[1] == 7
        return -8.0 * obs[:, 6:7] * obs[:, 1:2]

    def plain(obs):
        assert obs.shape[1] == 6
        return -8.0 * np.float32(mu) * obs[:, 1:2]

    kw = dict(mu=mu, u_max=0.1)
    a = evaluate(with_ctx, "suppress", env_kwargs={**kw, "observe_params": ("mu",)}, n=3, periods=60,
                 transient=10, seed=2)
    b = evaluate(plain, "suppress", env_kwargs=kw, n=3, periods=60, transient=10, seed=2)
    for key in ("return", "u_rms", "K", "lambda1"):
        assert np.array_equal(a.per_ic[key], b.per_ic[key]), key
    assert a.metrics["u_rms"] > 0
    with pytest.raises(ValueError, match="randomize"):
        evaluate(plain, "suppress", env_kwargs={**kw, "randomize": {"mu": (0.2, 0.3)}}, n=2, periods=60,
                 transient=10)


def test_python_rows_get_distinct_names_and_one_stated_reward():
    import warnings

    from agents import controllers as C
    from agents.evaluate import evaluate, format_table, policy_name

    assert policy_name(C.DelayedFeedback(0.1, 0.05, 0.1)) == "DelayedFeedback(K=0.05, Kv=0.1)"
    assert policy_name(C.ZeroControl(0.1)) == "ZeroControl()"

    def my_policy(obs):
        return np.zeros((len(obs), 1), np.float32)

    assert policy_name(my_policy) == "my_policy"
    ev = dict(n=2, periods=60, transient=10)
    a = evaluate(C.ZeroControl(0.1), **ev)
    b = evaluate(C.DelayedFeedback(0.1, 0.05, 0.1), **ev)
    c = evaluate(C.ZeroControl(0.1), **ev)
    assert (a.name, b.name) == ("ZeroControl()", "DelayedFeedback(K=0.05, Kv=0.1)")
    assert a.reward == {"effort_weight": 0.5, "termination_penalty": 10.0}
    text = format_table([a, b, c])
    assert "ZeroControl() (2)" in text  # a repeated name is numbered
    assert "reward (every row)" in text and "effort_weight=0.5" in text
    for header in ("return", "u_steady", "in_well", "captured", "t_capture"):
        assert f"\n  {header} " in text, header  # every column has a legend line
    assert "captured vs regular" in text
    # rows scored under different rewards: said in the header, and warned
    d = evaluate(C.ZeroControl(0.1), env_kwargs={"effort_weight": 3.0}, **ev)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        text = format_table([a, d])
    assert any("different rewards" in str(x.message) for x in w)
    assert "reward DIFFERS between rows" in text and "effort_weight=3" in text
    # a row at other env arguments is marked and its arguments listed
    e = evaluate(C.ZeroControl(0.1), env_kwargs={"mu": 0.3}, **ev)
    text = format_table([a, e], legend=False)
    assert "ZeroControl() (2) *" in text and "* ZeroControl() (2): evaluated at mu=0.3" in text
