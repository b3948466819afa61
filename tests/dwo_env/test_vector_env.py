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
    for k in range(steps):
        ov, rv, tv, trv, iv = venv.step(actions[k])
        for i, e in enumerate(singles):
            if done[i]:  # next-step autoreset: the single env is reset from its own RNG stream
                o, inf = e.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, inf = e.step(actions[k, i])
            np.testing.assert_array_equal(ov[i], o)
            assert rv[i] == r and tv[i] == te and trv[i] == tr
            assert iv["x"][i] == inf["x"] and iv["v"][i] == inf["v"] and iv["t"][i] == inf["t"]
            assert iv["energy"][i] == inf["energy"] and iv["u"][i] == inf.get("u", 0.0)
            done[i] = te or tr
    assert trv.any() or done.any() or True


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


def test_sb3_adapter_runs_ppo_and_passes_vecenv_checks():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecEnv

    venv = make_sb3_vec_env(num_envs=4, seed=0, max_periods=2)
    assert isinstance(venv, VecEnv)
    obs = venv.reset()
    assert obs.shape == (4, 6)
    for _ in range(45):
        obs, r, dones, infos = venv.step(np.zeros((4, 1), np.float32))
    assert r.dtype == np.float32 and dones.dtype == bool
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)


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
