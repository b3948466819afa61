"""The SB3 adapter (make_sb3_vec_env) against SB3's own DummyVecEnv over single envs."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import gymnasium as gym  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize  # noqa: E402

import dwo_env  # noqa: E402,F401
from dwo_env.vector_env import make_sb3_vec_env  # noqa: E402


def _pair(N, seed, **kw):
    fast = make_sb3_vec_env(N, seed=seed, **kw)
    ref = DummyVecEnv([lambda: gym.make("DoubleWell-v0", **kw) for _ in range(N)])
    ref.seed(seed)
    return fast, ref


def _same_info(a: dict, b: dict, where: str):
    assert set(a) == set(b), f"{where}: keys {sorted(set(a) ^ set(b))} differ"
    for key in a:
        if key == "terminal_observation":
            np.testing.assert_array_equal(a[key], b[key], err_msg=f"{where}: {key}")
        else:
            assert a[key] == b[key], f"{where}: {key}: {a[key]!r} != {b[key]!r}"
            assert type(a[key]) is type(b[key]) or isinstance(a[key], float), f"{where}: {key} type"


@pytest.mark.parametrize("task,mu,extra", [("suppress", 0.24, {}), ("jump", 0.05, {}),
                                           ("suppress", 0.6, {"x_bound": 1.2, "init_x": 1.2})])
def test_adapter_matches_dummy_vec_env_of_single_envs(task, mu, extra):
    # short episodes: truncations (max_periods) and, with a tight x_bound, terminations happen
    N, steps = 3, 130
    fast, ref = _pair(N, 7, task=task, mu=mu, max_periods=2, **extra)
    np.testing.assert_array_equal(fast.reset(), ref.reset())
    for i in range(N):
        _same_info(fast.reset_infos[i], ref.reset_infos[i], f"reset env {i}")
    actions = np.random.default_rng(1).uniform(-1.5, 1.5, (steps, N, 1)).astype(np.float32)
    n_trunc = n_term = 0
    for k in range(steps):
        o1, r1, d1, i1 = fast.step(actions[k])
        o2, r2, d2, i2 = ref.step(actions[k])
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        assert r1.dtype == r2.dtype and d1.dtype == d2.dtype
        for i in range(N):
            _same_info(i1[i], i2[i], f"step {k} env {i}")
            if d1[i]:
                _same_info(fast.reset_infos[i], ref.reset_infos[i], f"reset info, step {k} env {i}")
                n_trunc += i1[i]["TimeLimit.truncated"]
                n_term += not i1[i]["TimeLimit.truncated"]
    assert n_trunc > 0
    if extra:
        assert n_term > 0
    # the per-step keys callbacks read
    for key in ("cost", "energy", "mu_ratio", "u", "x", "v", "t", "saturated", "well", "in_well"):
        assert key in i1[0]


def test_vec_monitor_info_keywords_and_vec_normalize():
    N = 4
    venv = VecNormalize(VecMonitor(make_sb3_vec_env(N, seed=0, mu=0.6, max_periods=1),
                                   info_keywords=("cost", "mu_ratio")), gamma=0.99)
    venv.reset()
    episodes = []
    for _ in range(45):  # 20 steps an episode
        obs, r, dones, infos = venv.step(np.ones((N, 1), np.float32))
        for i in np.flatnonzero(dones):
            episodes.append(infos[i]["episode"])
            raw = infos[i]["terminal_observation"]
            assert raw.shape == (6,) and np.isfinite(raw).all()
    assert len(episodes) == 2 * N
    from dwo_env.settings import make_settings, melnikov_info

    ratio = melnikov_info(make_settings(mu=0.6).params)["mu_ratio"]
    for ep in episodes:
        # VecMonitor copies the info keywords of the episode's last step into its summary
        assert ep["l"] == 20 and ep["cost"] in (0.0, 1.0)
        assert ep["mu_ratio"] == ratio
    # VecNormalize learned running statistics from the adapter's observations and normalizes
    assert venv.obs_rms.count > 40 * N
    raw = venv.get_original_obs()
    assert not np.allclose(obs, raw)
    np.testing.assert_allclose(obs, venv.normalize_obs(raw), rtol=1e-6)


def test_get_set_attr_and_env_method():
    venv = make_sb3_vec_env(3, seed=0, task="jump", mu=0.05)
    venv.reset()
    assert venv.get_attr("u_max") == [0.1, 0.1, 0.1]
    assert venv.get_attr("task", indices=[1]) == ["jump"]
    assert venv.get_attr("params")[0].mu == 0.05
    assert venv.get_attr("render_mode") == [None] * 3
    assert venv.get_attr("metadata")[0]["render_fps"] == 30
    assert venv.has_attr("dt") and not venv.has_attr("no_such_attribute")
    with pytest.raises(AttributeError, match="no attribute 'no_such_attribute'"):
        venv.get_attr("no_such_attribute")
    venv.set_attr("u_max", 0.2)
    assert venv.get_attr("u_max") == [0.2] * 3
    with pytest.raises(ValueError, match="only be set for all"):
        venv.set_attr("u_max", 0.3, indices=[0])
    assert venv.env_method("get_wrapper_attr", "task") == ["jump"] * 3
    assert venv.env_method("has_wrapper_attr", "nope", indices=[0]) == [False]
    with pytest.raises(AttributeError, match="supports"):
        venv.env_method("reset")


def test_randomized_params_per_env():
    venv = make_sb3_vec_env(3, seed=0, randomize={"mu": (0.2, 0.3)})
    venv.reset()
    mus = [p.mu for p in venv.get_attr("params")]
    assert len(set(mus)) == 3 and all(0.2 <= m <= 0.3 for m in mus)
    # the info's Melnikov ratio is each env's own
    _, _, _, infos = venv.step(np.zeros((3, 1), np.float32))
    ratios = [infos[i]["mu_ratio"] for i in range(3)]
    np.testing.assert_allclose(np.array(ratios) / np.array(mus), ratios[0] / mus[0])


def test_render_frames_and_video_recorder(tmp_path):
    pytest.importorskip("moviepy")
    from stable_baselines3.common.vec_env import VecVideoRecorder

    venv = make_sb3_vec_env(2, seed=0, render_mode="rgb_array", max_periods=1)
    assert venv.render_mode == "rgb_array"
    venv.reset()
    frames = venv.get_images()
    assert len(frames) == 2 and frames[0].shape == (320, 320, 3) and frames[0].dtype == np.uint8
    assert not np.array_equal(frames[0], frames[1])  # different initial states
    rec = VecVideoRecorder(venv, str(tmp_path), record_video_trigger=lambda k: k == 0,
                           video_length=25)
    rec.reset()
    for _ in range(30):
        rec.step(np.zeros((2, 1), np.float32))
    rec.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
    with pytest.raises(ValueError, match="render_mode='human'"):
        make_sb3_vec_env(2, render_mode="human")


def test_info_keys_selects_the_passed_keys():
    venv = make_sb3_vec_env(2, seed=0, info_keys=("cost",), max_periods=1)
    venv.reset()
    assert all(set(i) == set() for i in venv.reset_infos)  # a reset has no cost
    for k in range(20):
        _, _, dones, infos = venv.step(np.zeros((2, 1), np.float32))
        expected = {"cost", "TimeLimit.truncated"} | ({"terminal_observation"} if dones[0] else set())
        assert set(infos[0]) == expected
    assert dones.all()
    bare = make_sb3_vec_env(2, seed=0, info_keys=())
    bare.reset()
    assert set(bare.step(np.zeros((2, 1), np.float32))[3][0]) == {"TimeLimit.truncated"}
    with pytest.raises(ValueError, match="info_keys"):
        make_sb3_vec_env(2, info_keys="cost")


def test_the_adapter_class_is_importable_and_wraps_a_given_batched_env():
    import subprocess
    import sys

    from dwo_env.sb3 import DoubleWellSB3VecEnv
    from dwo_env.vector_env import DoubleWellVectorEnv

    made = make_sb3_vec_env(3, seed=4, mu=0.3)
    direct = DoubleWellSB3VecEnv(DoubleWellVectorEnv(3, autoreset_mode="same_step", mu=0.3), seed=4)
    assert type(made) is DoubleWellSB3VecEnv
    np.testing.assert_array_equal(made.reset(), direct.reset())
    acts = np.linspace(-1, 1, 3).reshape(3, 1)
    for _ in range(5):
        a, b = made.step(acts), direct.step(acts)
        for x, y in zip(a[:3], b[:3]):
            np.testing.assert_array_equal(x, y)
        assert a[3] == b[3]
    with pytest.raises(ValueError, match="same_step"):
        DoubleWellSB3VecEnv(DoubleWellVectorEnv(2))  # next_step autoreset is not SB3's convention
    # the batched env and the adapter's constructor module load without SB3
    code = ("import sys, dwo_env.vector_env, gymnasium as gym; gym.make_vec('DoubleWell-v0', num_envs=2, "
            "vectorization_mode='vector_entry_point'); assert 'stable_baselines3' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)
