import gymnasium as gym
import numpy as np
import pytest

from dwo_env.env import DoubleWellEnv
from dwo_env.vector_env import DoubleWellVectorEnv, make_sb3_vec_env


def test_make_vec_returns_native_vector_env():
    envs = gym.make_vec("DoubleWell-v0", num_envs=8, vectorization_mode="vector_entry_point", mu=0.3)
    assert isinstance(envs, DoubleWellVectorEnv)
    assert envs.num_envs == 8 and envs.params.mu == 0.3
    assert envs.observation_space.shape == (8, 6) and envs.action_space.shape == (8, 1)
    assert envs.max_steps == 2000
    # the episode length has one source, max_periods, in the SB3 adapter as in gym.make;
    # max_episode_steps only shortens it
    assert make_sb3_vec_env(2, max_periods=200).venv.max_steps == 200 * 20
    assert make_sb3_vec_env(2, max_periods=200, max_episode_steps=3000).venv.max_steps == 3000


@pytest.mark.parametrize("task,mu", [("suppress", 0.05), ("suppress", 0.24), ("jump", 0.05)])
def test_vector_matches_single_envs_bitwise(task, mu):
    N, steps = 6, 200
    kw = dict(task=task, mu=mu, max_periods=4)  # short episodes: autoresets happen (next-step mode)
    venv = DoubleWellVectorEnv(N, **kw)
    singles = [DoubleWellEnv(**kw) for _ in range(N)]
    actions = np.random.default_rng(0).uniform(-1.5, 1.5, size=(steps, N, 1)).astype(np.float32)
    obs_v, info_v = venv.reset(seed=10)
    obs_s = []
    for i, e in enumerate(singles):
        o, inf = e.reset(seed=10 + i)
        obs_s.append(o)
        assert inf["x"] == info_v["x"][i]
    np.testing.assert_array_equal(obs_v, np.array(obs_s))
    done = np.zeros(N, bool)
    resets = 0
    for k in range(steps):
        ov, rv, tv, trv, iv = venv.step(actions[k])
        for i, e in enumerate(singles):
            if done[i]:  # next-step autoreset: the single env is reset from its own RNG stream
                o, inf = e.reset()
                resets += 1
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, inf = e.step(actions[k, i])
            np.testing.assert_array_equal(ov[i], o)
            assert rv[i] == r and tv[i] == te and trv[i] == tr
            assert iv["x"][i] == inf["x"] and iv["v"][i] == inf["v"] and iv["t"][i] == inf["t"]
            assert iv["energy"][i] == inf["energy"] and iv["u"][i] == inf.get("u", 0.0)
            done[i] = te or tr
    # the comparison covered autoresets: 200 steps are 2.5 episodes of 80 steps (or fewer, on
    # termination), so every env was reset at least twice
    assert resets >= 2 * N


def test_same_step_autoreset_reports_final_obs():
    venv = DoubleWellVectorEnv(3, max_periods=1, autoreset_mode="same_step")
    venv.reset(seed=0)
    for k in range(20):
        obs, r, term, trunc, infos = venv.step(np.zeros((3, 1), np.float32))
    assert trunc.all()
    assert infos["_final_obs"].all() and infos["final_obs"].shape == (3, 6)
    # the returned observation is the new episode's first one: delayed state equals state
    np.testing.assert_array_equal(obs[:, :2], obs[:, 4:6])
    assert (infos["t"] == 0).all()


def test_vector_bad_input():
    with pytest.raises(ValueError, match="num_envs"):
        DoubleWellVectorEnv(0)
    with pytest.raises(ValueError, match="u_max"):
        DoubleWellVectorEnv(2, u_max=-1)
    venv = DoubleWellVectorEnv(2)
    with pytest.raises(RuntimeError, match="before reset"):
        venv.step(np.zeros((2, 1)))
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 1)))
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.array([[0.0], [np.nan]]))
    with pytest.raises(ValueError, match="autoreset_mode"):
        DoubleWellVectorEnv(2, autoreset_mode="sometimes")


def test_vector_reset_options_and_seeds():
    venv = DoubleWellVectorEnv(3)
    obs, info = venv.reset(options={"x0": [0.1, 0.2, 0.3], "v0": 0.0})
    np.testing.assert_array_equal(info["x"], [0.1, 0.2, 0.3])
    a, _ = venv.reset(seed=[1, 2, 3])
    b, _ = venv.reset(seed=1)
    np.testing.assert_array_equal(a, b)


def test_native_vector_env_matches_gymnasium_sync_vector_env():
    # against Gymnasium's SyncVectorEnv over gym.make'd single envs (TimeLimit, OrderEnforcing,
    # PassiveEnvChecker wrappers), compared with Gymnasium's data_equivalence (its
    # check_environments_match does not take vector envs): same spaces, and with the same seed
    # and random actions the same observations, rewards, terminations, truncations and info
    # values, over several autoresets (next-step mode in both)
    from gymnasium.utils.env_checker import data_equivalence

    kw = dict(task="jump", mu=0.24, max_periods=2, max_episode_steps=40)
    native = gym.make_vec("DoubleWell-v0", num_envs=4, vectorization_mode="vector_entry_point", **kw)
    sync = gym.make_vec("DoubleWell-v0", num_envs=4, vectorization_mode="sync", **kw)
    assert isinstance(native, DoubleWellVectorEnv) and not isinstance(sync, DoubleWellVectorEnv)
    assert native.action_space == sync.action_space
    assert native.observation_space == sync.observation_space
    native.action_space.seed(7)
    (oa, ia), (ob, ib) = native.reset(seed=7), sync.reset(seed=7)
    assert data_equivalence(oa, ob)
    ends = 0
    for step in range(150):
        act = native.action_space.sample()
        a, b = native.step(act), sync.step(act)
        for name, xa, xb in zip(("obs", "reward", "terminated", "truncated"), a[:4], b[:4]):
            assert data_equivalence(xa, xb, exact=True), (step, name, xa, xb)
        # every info value of the sync env, where its mask is set, is the native env's
        # (the native env reports "cost" in reset rows too, where the sync env has none)
        # ("TimeLimit.truncated" is added by rl-zoo3's patch of gymnasium's TimeLimit once
        # rl_zoo3 has been imported in this process: a wrapper's key, not the env's)
        keys = [k for k in b[4] if not k.startswith("_") and k != "TimeLimit.truncated"]
        assert {"x", "v", "t", "u", "energy", "well", "target_well"} <= set(keys)
        for key in keys:
            m = b[4]["_" + key]
            np.testing.assert_array_equal(a[4][key][m], b[4][key][m], err_msg=f"{key} at step {step}")
        ends += int((a[2] | a[3]).sum())
    assert ends >= 4 * 3  # 150 steps: at least three 40-step episodes ended in every env


def _check_vector_env(venv, steps=60, seed=0):
    """What Gymnasium's VectorEnv API promises (Gymnasium ships no vector-env checker): batched
    spaces, reset/step return types, dtypes and shapes, observations in the space, info values
    with their ``_key`` masks, seeded determinism."""
    N = venv.num_envs
    assert venv.observation_space.shape == (N,) + venv.single_observation_space.shape
    assert venv.action_space.shape == (N,) + venv.single_action_space.shape
    venv.action_space.seed(seed)
    obs, infos = venv.reset(seed=seed)
    assert isinstance(infos, dict) and obs.dtype == venv.single_observation_space.dtype
    assert venv.observation_space.contains(obs)
    trace = [obs]
    for _ in range(steps):
        obs, r, term, trunc, infos = venv.step(venv.action_space.sample())
        assert venv.observation_space.contains(obs), obs
        assert r.shape == term.shape == trunc.shape == (N,)
        assert np.issubdtype(r.dtype, np.floating) and np.isfinite(r).all()
        assert term.dtype == bool and trunc.dtype == bool
        for key, val in infos.items():
            if key.startswith("_") or isinstance(val, dict):
                continue
            assert len(val) == N and infos["_" + key].dtype == bool, key
        trace.append(obs)
    venv.action_space.seed(seed)
    obs, _ = venv.reset(seed=seed)
    np.testing.assert_array_equal(obs, trace[0])
    for k in range(steps):
        obs = venv.step(venv.action_space.sample())[0]
        np.testing.assert_array_equal(obs, trace[k + 1])


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
@pytest.mark.parametrize("task", ["suppress", "jump"])
def test_native_vector_env_passes_vector_env_checks(task, mode):
    # max_periods=1: episodes of 20 steps, so the 60 checked steps include autoresets
    _check_vector_env(DoubleWellVectorEnv(3, task, autoreset_mode=mode, max_periods=1, mu=0.24))


def test_sb3_adapter_trains_ppo_under_vec_check_nan():
    # SB3 has no VecEnv checker; VecCheckNan is its runtime check (raises on a NaN/inf
    # observation, reward or action); SB3's check_env on the single env is in test_env.py
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecCheckNan, VecEnv

    venv = make_sb3_vec_env(num_envs=4, seed=0, max_periods=2)
    assert isinstance(venv, VecEnv)
    assert venv.observation_space == venv.venv.single_observation_space
    assert venv.action_space == venv.venv.single_action_space
    checked = VecCheckNan(venv, raise_exception=True)
    obs = checked.reset()
    assert obs.shape == (4, 6) and venv.observation_space.contains(obs[0])
    n_done = 0
    for _ in range(45):
        obs, r, dones, infos = checked.step(np.zeros((4, 1), np.float32))
        assert r.shape == (4,) and dones.shape == (4,) and len(infos) == 4
        assert all(venv.observation_space.contains(o) for o in obs)
        n_done += int(dones.sum())
    assert r.dtype == np.float32 and dones.dtype == bool
    assert n_done == 4  # each env's 40-step episode ended once
    model = PPO("MlpPolicy", checked, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    assert model.num_timesteps == 256
    with pytest.raises(ValueError, match="found nan in actions"):  # the check is live
        checked.step(np.full((4, 1), np.nan, np.float32))


# ------------------------------------------------------------------ issue 13 / 12: actions, options
@pytest.mark.parametrize("actions", [np.ones((3, 1), bool), np.ones((3, 1), complex),
                                     np.array([[object()]] * 3, dtype=object), np.array([["0.5"]] * 3)])
def test_vector_env_refuses_non_real_actions(actions):
    venv = DoubleWellVectorEnv(3)
    venv.reset(seed=0)
    with pytest.raises(TypeError, match=r"actions must be a real array of shape \(3, 1\)"):
        venv.step(actions)


@pytest.mark.parametrize("shape", [(3, 2), (1, 3), (2,), (3, 1, 1), ()])
def test_vector_env_and_sb3_adapter_refuse_wrong_shapes(shape):
    venv = DoubleWellVectorEnv(3)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(3, 1\)"):
        venv.step(np.zeros(shape))
    pytest.importorskip("stable_baselines3")
    sb3 = make_sb3_vec_env(num_envs=3, seed=0)
    sb3.reset()
    with pytest.raises(ValueError, match=r"actions must have shape \(3, 1\)"):
        sb3.step_async(np.zeros(shape))
    with pytest.raises(TypeError, match="actions must be a real array"):
        sb3.step_async(np.ones((3, 1), bool))


def test_vector_reset_with_t0_equals_single_env_bitwise():
    # the phase of a reset at t0 used NumPy's cos/sin (last-bit differences from math.cos)
    t0 = np.array([0.3, 1.7, 123.456])
    venv = DoubleWellVectorEnv(3)
    vobs, _ = venv.reset(seed=5, options={"t0": t0})
    for i in range(3):
        env = DoubleWellEnv()
        obs, _ = env.reset(seed=5 + i, options={"t0": float(t0[i])})
        assert obs.tobytes() == vobs[i].tobytes()
    for _ in range(30):
        vobs, vr, *_ = venv.step(np.full((3, 1), 0.3, np.float32))
    for i in range(3):
        env = DoubleWellEnv()
        env.reset(seed=5 + i, options={"t0": float(t0[i])})
        for _ in range(30):
            obs, r, *_ = env.step(np.array([0.3], np.float32))
        assert obs.tobytes() == vobs[i].tobytes() and np.float64(r).tobytes() == vr[i].tobytes()
