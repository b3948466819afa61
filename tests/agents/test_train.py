"""End-to-end pipeline checks: short training runs, reload (rl-zoo3: tests/agents/test_rlzoo.py)."""

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")


def test_short_ppo_run_saves_everything_and_reloads_identically(tmp_path):
    import stable_baselines3 as sb3

    from agents.evaluate import evaluate
    from agents.train import learning_curve, load_hyperparams, train

    run = train("ppo", "suppress", seed=1, timesteps=2048, out=str(tmp_path), name="r",
                hyperparams={"n_steps": 128, "batch_size": 256, "n_epochs": 1},
                env_kwargs={"max_periods": 5}, progress_bar=False)
    for f in ("model.zip", "config.yml", "command.txt", "args.json", "versions.json", "progress.csv"):
        assert (run / f).exists(), f
    args = json.loads((run / "args.json").read_text())
    assert args["seed"] == 1 and args["n_timesteps"] == 2048
    ts, rew = learning_curve(run)
    assert len(ts) >= 1 and np.isfinite(rew).all()
    model = sb3.PPO.load(run / "model.zip", device="cpu")
    kw = load_hyperparams("ppo", "suppress")["env_kwargs"]
    kw.pop("task")
    r1 = evaluate(model, "suppress", env_kwargs=kw, n=4, periods=70, transient=10)
    model2 = sb3.PPO.load(run / "model.zip", device="cpu")
    r2 = evaluate(model2, "suppress", env_kwargs=kw, n=4, periods=70, transient=10)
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


def test_sac_short_run(tmp_path):
    from agents.train import train

    run = train("sac", "suppress", seed=0, timesteps=300, out=str(tmp_path), name="s",
                hyperparams={"learning_starts": 100, "n_envs": 2}, env_kwargs={"max_periods": 2},
                progress_bar=False)
    assert (run / "model.zip").exists()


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
