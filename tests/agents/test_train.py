"""End-to-end pipeline checks: short training runs, reload, rl-zoo3 entry point."""

import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")


def _keep_model():
    """An SB3 callback whose ``trained`` is the in-memory model at the end of training
    (train() returns the run folder, not the model)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Keep(BaseCallback):
        trained = None

        def _on_step(self):
            return True

        def _on_training_end(self):
            self.trained = self.model

    return Keep()


def _probe_obs(space, n=64, seed=0):
    """Observations spread over the observation space (its bounds are +-10, +-1)."""
    rng = np.random.default_rng(seed)
    hi = np.minimum(space.high, 2.0)
    return rng.uniform(-hi, hi, size=(n,) + space.shape).astype(np.float32)


def test_short_ppo_run_saves_everything_and_reloads_identically(tmp_path):
    import stable_baselines3 as sb3
    import torch

    from agents.evaluate import evaluate
    from agents.train import learning_curve, load_hyperparams, train

    keep = _keep_model()
    run = train("ppo", "suppress", seed=1, timesteps=2048, out=str(tmp_path), name="r",
                hyperparams={"n_steps": 128, "batch_size": 256, "n_epochs": 1},
                env_kwargs={"max_periods": 5}, progress_bar=False, callback=keep)
    for f in ("model.zip", "config.yml", "command.txt", "args.json", "versions.json", "progress.csv"):
        assert (run / f).exists(), f
    args = json.loads((run / "args.json").read_text())
    assert args["seed"] == 1 and args["n_timesteps"] == 2048
    ts, rew = learning_curve(run)
    assert len(ts) >= 1 and np.isfinite(rew).all()
    trained = keep.trained  # the model in memory at the end of training
    assert trained is not None and trained.num_timesteps == 2048
    model = sb3.PPO.load(run / "model.zip", device="cpu")
    # same weights, same actions and values as the in-memory model
    sd_t, sd_l = trained.policy.state_dict(), model.policy.state_dict()
    assert sd_t.keys() == sd_l.keys()
    for k in sd_t:
        assert torch.equal(sd_t[k], sd_l[k]), k
    obs = _probe_obs(model.observation_space)
    a_t = trained.predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], a_t)
    assert np.ptp(a_t) > 0  # the probe is not degenerate
    with torch.no_grad():
        v_t = trained.policy.predict_values(trained.policy.obs_to_tensor(obs)[0])
        v_l = model.policy.predict_values(model.policy.obs_to_tensor(obs)[0])
    assert torch.equal(v_t, v_l)
    # and the same closed-loop diagnostics
    kw = load_hyperparams("ppo", "suppress")["env_kwargs"]
    kw.pop("task")
    r1 = evaluate(trained, "suppress", env_kwargs=kw, n=4, periods=70, transient=10)
    r2 = evaluate(model, "suppress", env_kwargs=kw, n=4, periods=70, transient=10)
    for key in ("return", "u_rms", "lambda1", "K"):
        np.testing.assert_array_equal(r1.per_ic[key], r2.per_ic[key])


def test_training_is_reproducible_from_seed(tmp_path):
    from agents.train import train

    kw = dict(timesteps=1024, hyperparams={"n_steps": 64, "batch_size": 128, "n_epochs": 1},
              env_kwargs={"max_periods": 3}, progress_bar=False, out=str(tmp_path))
    a = train("ppo", "jump", seed=3, name="a", **kw)
    b = train("ppo", "jump", seed=3, name="b", **kw)
    import stable_baselines3 as sb3

    pa = sb3.PPO.load(a / "model.zip").policy.state_dict()
    pb = sb3.PPO.load(b / "model.zip").policy.state_dict()
    for k in pa:
        assert (pa[k] == pb[k]).all(), k


def test_sac_short_run_saves_a_model_that_predicts_with_its_hyperparameters(tmp_path):
    import stable_baselines3 as sb3
    import yaml

    from agents.train import train

    keep = _keep_model()
    run = train("sac", "suppress", seed=0, timesteps=300, out=str(tmp_path), name="s",
                hyperparams={"learning_starts": 100, "n_envs": 2, "buffer_size": 1000},
                env_kwargs={"max_periods": 2}, progress_bar=False, callback=keep)
    model = sb3.SAC.load(run / "model.zip", device="cpu")
    # the overrides and the rest of agents/hyperparams/sac.yml reached the model
    cfg = yaml.safe_load((run / "config.yml").read_text())
    assert cfg["learning_starts"] == 100 and cfg["n_envs"] == 2 and cfg["env_kwargs"]["max_periods"] == 2
    assert model.learning_starts == 100 and model.n_envs == 2 and model.buffer_size == 1000
    assert model.batch_size == cfg["batch_size"] == 256
    assert model.gamma == cfg["gamma"] and model.tau == cfg["tau"]
    assert model.learning_rate == float(cfg["learning_rate"])
    assert model.policy.net_arch == [64, 64]
    assert model.num_timesteps >= 300
    # it predicts actions in the box, the same as the model that was trained
    obs = _probe_obs(model.observation_space)
    a = model.predict(obs, deterministic=True)[0]
    assert a.shape == (64, 1) and np.all(np.abs(a) <= 1.0) and np.ptp(a) > 0
    np.testing.assert_array_equal(a, keep.trained.predict(obs, deterministic=True)[0])
    # and it was trained: the actor left its initialisation (past learning_starts)
    from dwo_env.vector_env import make_sb3_vec_env

    fresh = sb3.SAC("MlpPolicy", make_sb3_vec_env(2, seed=0, max_periods=2), seed=0, device="cpu",
                    buffer_size=1000, policy_kwargs={"net_arch": [64, 64]})
    assert not np.array_equal(fresh.predict(obs, deterministic=True)[0], a)


def test_rl_zoo3_entry_point(tmp_path):
    pytest.importorskip("rl_zoo3")
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "DoubleWell-v0",
           "--gym-packages", "dwo_env", "-n", "300", "--eval-freq", "-1", "-f", str(tmp_path), "--seed", "0"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "ppo" / "DoubleWell-v0_1" / "DoubleWell-v0.zip").exists()


def test_widen_inputs_keeps_the_policy_on_old_columns():
    import numpy as np
    import stable_baselines3 as sb3

    from agents.train import widen_inputs
    from dwo_env.vector_env import make_sb3_vec_env

    small = sb3.PPO("MlpPolicy", make_sb3_vec_env(2, seed=0, task="suppress"), seed=0, device="cpu")
    big = sb3.PPO("MlpPolicy", make_sb3_vec_env(2, seed=0, task="suppress", observe_params=("mu", "q")),
                  seed=1, device="cpu")
    obs = np.random.default_rng(0).uniform(-1, 1, (5, 6)).astype(np.float32)
    wide = np.concatenate([obs, np.random.default_rng(1).uniform(0, 3, (5, 2)).astype(np.float32)], 1)
    before = big.predict(wide, deterministic=True)[0]
    widen_inputs(small.policy, big.policy)
    a_small = small.predict(obs, deterministic=True)[0]
    a_big = big.predict(wide, deterministic=True)[0]
    assert not np.allclose(before, a_small)  # the copy changed something
    np.testing.assert_allclose(a_small, a_big, rtol=0, atol=1e-6)
    v_small = small.policy.predict_values(small.policy.obs_to_tensor(obs)[0])
    v_big = big.policy.predict_values(big.policy.obs_to_tensor(wide)[0])
    np.testing.assert_allclose(v_small.detach().numpy(), v_big.detach().numpy(), rtol=0, atol=1e-6)
    with pytest.raises(ValueError, match="cannot widen"):
        widen_inputs(big.policy, small.policy)


def test_widen_inputs_refuses_sac():
    import stable_baselines3 as sb3

    from agents.train import widen_inputs
    from dwo_env.vector_env import make_sb3_vec_env

    kw = dict(learning_starts=10, buffer_size=100, device="cpu")
    small = sb3.SAC("MlpPolicy", make_sb3_vec_env(1, seed=0, task="suppress"), **kw)
    big = sb3.SAC("MlpPolicy", make_sb3_vec_env(1, seed=0, task="suppress", observe_params="mu"), **kw)
    with pytest.raises(ValueError, match="actor-critic"):
        widen_inputs(small.policy, big.policy)
