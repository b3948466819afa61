"""End-to-end pipeline checks: short training runs, reload (rl-zoo3: tests/agents/test_rlzoo.py)."""

import json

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
                hyperparams={"n_steps": 128, "batch_size": 256, "n_epochs": 1, "n_envs": 16},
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

    kw = dict(timesteps=1024, hyperparams={"n_steps": 64, "batch_size": 128, "n_epochs": 1, "n_envs": 16},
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


def test_reset_log_std_sets_every_dimension_and_refuses_bad_values():
    import stable_baselines3 as sb3
    import torch

    from agents.train import reset_log_std
    from dwo_env.vector_env import make_sb3_vec_env

    ppo = sb3.PPO("MlpPolicy", make_sb3_vec_env(1, seed=0, task="suppress"), seed=0, device="cpu",
                  policy_kwargs={"log_std_init": -1.0})
    reset_log_std(ppo.policy, -2.5)
    assert torch.equal(ppo.policy.log_std.detach(), torch.full_like(ppo.policy.log_std, -2.5))
    for bad in (float("nan"), 3.0, -21.0, "x"):
        with pytest.raises(ValueError, match=r"init_log_std.*\[-20, 2\]"):
            reset_log_std(ppo.policy, bad)
    sde = sb3.PPO("MlpPolicy", make_sb3_vec_env(1, seed=0, task="suppress"), seed=0, device="cpu",
                  use_sde=True)
    with pytest.raises(ValueError, match="no state-independent log_std"):
        reset_log_std(sde.policy, -2.0)


def test_init_log_std_resets_the_warm_start_and_is_refused_without_one(tmp_path):
    import yaml
    from stable_baselines3.common.callbacks import BaseCallback

    from agents.train import algo_class, train

    with pytest.raises(ValueError, match="init_log_std.*only with init_model"):
        train("ppo", "suppress", seed=0, timesteps=128, out=str(tmp_path), name="x",
              hyperparams=dict(_TINY["hyperparams"], init_log_std=-2.0),
              env_kwargs=_TINY["env_kwargs"], progress_bar=False)
    assert not (tmp_path / "x").exists()  # refused before the run folder is made
    src = train("ppo", "suppress", seed=0, timesteps=128, out=str(tmp_path), name="src", **_TINY)
    src_model = algo_class("ppo").load(src / "model.zip", device="cpu")
    src_std = src_model.policy.log_std.detach().clone()

    class AtStart(BaseCallback):
        seen = None

        def _on_training_start(self):
            AtStart.seen = self.model.policy.log_std.detach().clone()

        def _on_step(self):
            return True

    for log_std in (None, -2.75):
        hp = dict(_TINY["hyperparams"], **({} if log_std is None else {"init_log_std": log_std}))
        run = train("ppo", "suppress", seed=0, timesteps=128, out=str(tmp_path),
                    name=f"ft{log_std}", hyperparams=hp, env_kwargs=_TINY["env_kwargs"],
                    progress_bar=False, init_model=src / "model.zip", callback=AtStart())
        want = src_std if log_std is None else src_std.new_full(src_std.shape, log_std)
        assert AtStart.seen.equal(want)
        cfg = yaml.safe_load((run / "config.yml").read_text())
        assert cfg.get("init_log_std") == log_std


_TINY = dict(hyperparams={"n_steps": 64, "batch_size": 128, "n_epochs": 1, "n_envs": 2},
             env_kwargs={"max_periods": 5}, progress_bar=False)


def test_periodic_evaluation_checkpoints_and_resume(tmp_path):
    import csv

    import stable_baselines3 as sb3

    from agents.train import latest_checkpoint, learning_curve, train

    run = train("ppo", "suppress", seed=2, timesteps=512, out=str(tmp_path), name="r", eval_freq=256,
                eval_n=2, eval_periods=60, eval_transient=10, checkpoint_freq=256, **_TINY)
    with open(run / "evaluations.csv") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["timesteps"]) for r in rows] == [256, 512]
    assert "regular" in rows[0] and rows[0]["best"] == "1"
    best = json.loads((run / "best.json").read_text())
    assert best["metric"] == "regular" and best["timesteps"] in (256, 512)
    assert sb3.PPO.load(run / "best_model.zip", device="cpu").num_timesteps == best["timesteps"]
    # what chose best_model.zip is recorded for a card shipped from it (dwo reproduce retrains with it)
    assert json.loads((run / "args.json").read_text())["eval"] == {
        "eval_freq": 256, "eval_n": 2, "eval_periods": 60.0, "eval_transient": 10}
    with open(run / "progress.csv") as f:
        assert "eval/regular" in f.readline()
    path, steps = latest_checkpoint(run)
    assert steps == 512 and path.name == "model_512_steps.zip"
    assert (run / "checkpoints" / "model_256_steps.zip").exists()
    # resume from the latest checkpoint to 1024 steps in total: the step count carries on
    run2 = train(resume=run, timesteps=1024, eval_freq=256, eval_n=2, eval_periods=60, eval_transient=10,
                 checkpoint_freq=256, progress_bar=False)
    assert run2 == run
    model = sb3.PPO.load(run / "model.zip", device="cpu")
    assert model.num_timesteps == 1024
    assert model.n_steps == 64 and model.n_envs == 2  # the run's config, not the yml's
    args = json.loads((run / "args.json").read_text())
    assert args["n_timesteps"] == 1024 and args["seed"] == 2 and args["resumed_from"] == [512]
    with open(run / "evaluations.csv") as f:
        assert [int(r["timesteps"]) for r in csv.DictReader(f)] == [256, 512, 768, 1024]
    assert latest_checkpoint(run)[1] == 1024
    ts, _ = learning_curve(run)
    assert ts[0] <= 256 and ts[-1] == 1024 and (np.diff(ts) > 0).all()  # both parts, in order
    with pytest.raises(ValueError, match="latest checkpoint has 1024 steps"):
        train(resume=run, timesteps=1024, progress_bar=False)


def test_resume_needs_checkpoints(tmp_path):
    from agents.train import train

    run = train("ppo", "suppress", seed=0, timesteps=128, out=str(tmp_path), name="r", **_TINY)
    with pytest.raises(ValueError, match="no checkpoints"):
        train(resume=run, timesteps=256)
    with pytest.raises(ValueError, match="not a run folder"):
        train(resume=tmp_path / "nothing")


def test_tensorboard_and_progress_bar(tmp_path):
    pytest.importorskip("tensorboard")
    pytest.importorskip("rich")
    pytest.importorskip("tqdm")
    from agents.train import train

    kw = dict(_TINY, progress_bar=True)
    run = train("ppo", "suppress", seed=0, timesteps=256, out=str(tmp_path), name="tb", tensorboard=True, **kw)
    events = list((run / "tb").glob("events.out.tfevents.*"))
    assert events and events[0].stat().st_size > 0


def test_parse_seeds():
    from agents.train import parse_seeds

    assert parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert parse_seeds("1-2,7") == [1, 2, 7]
    assert parse_seeds(3) == [3]
    with pytest.raises(ValueError, match="seeds='4-1'"):
        parse_seeds("4-1")
    with pytest.raises(ValueError, match="distinct"):
        parse_seeds("1,1")


def test_linear_schedules_of_the_config_reach_the_model_and_survive_a_save(tmp_path):
    import stable_baselines3 as sb3

    from agents.train import LinearSchedule, make_model
    from dwo_env.vector_env import make_sb3_vec_env

    venv = make_sb3_vec_env(2, seed=0, task="suppress", max_periods=2)
    hp = {"n_steps": 32, "batch_size": 64, "learning_rate": "lin_1e-3", "clip_range": "lin_0.3"}
    model = make_model("ppo", hp, venv, 0)
    assert model.lr_schedule(1.0) == pytest.approx(1e-3) and model.lr_schedule(0.5) == pytest.approx(5e-4)
    assert model.clip_range(0.25) == pytest.approx(0.075)
    model.learn(64)
    assert model.policy.optimizer.param_groups[0]["lr"] < 1e-3  # decayed during learn
    model.save(tmp_path / "m.zip")
    loaded = sb3.PPO.load(tmp_path / "m.zip", device="cpu")
    assert loaded.lr_schedule(1.0) == pytest.approx(1e-3)
    assert repr(LinearSchedule(2e-4)) == "LinearSchedule(0.0002)"
    with pytest.raises(ValueError, match="learning_rate"):
        make_model("ppo", dict(hp, learning_rate="lin_fast"), venv, 0)


def test_a_linear_schedule_is_zero_past_the_budget_and_a_run_shorter_than_a_rollout_stays_finite():
    import torch

    from agents.train import LinearSchedule, make_model
    from dwo_env.vector_env import make_sb3_vec_env

    assert LinearSchedule(1e-3)(-0.25) == 0.0 and LinearSchedule(1e-3)(0.0) == 0.0
    # a 1-step budget: SB3 still collects one 64-step rollout, and its update sees
    # progress_remaining = 1 - 64 = -63 (rl-zoo3's schedule: lr = -0.063, gradient ascent)
    venv = make_sb3_vec_env(2, seed=0, task="suppress", max_periods=2)
    model = make_model("ppo", {"n_steps": 32, "batch_size": 64, "learning_rate": "lin_1e-3"}, venv, 0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(1)
    assert model.num_timesteps == 64
    assert model.policy.optimizer.param_groups[0]["lr"] == 0.0
    after = list(model.policy.parameters())
    assert all(torch.equal(a, b) for a, b in zip(before, after))  # lr 0: Adam leaves them as they were


def test_parameters_sha256_sees_the_weights_not_the_zip(tmp_path):
    """Two saves of one model (SB3's zips differ in what they record besides) share the digest;
    one changed weight changes it."""
    import torch

    from agents.train import algo_class, parameters_sha256, train

    run = train("ppo", "suppress", seed=0, timesteps=128, out=str(tmp_path), name="d", progress_bar=False,
                hyperparams={"n_steps": 64, "batch_size": 128, "n_epochs": 1, "n_envs": 2})
    a = algo_class("ppo").load(run / "model.zip", device="cpu")
    a.save(tmp_path / "again.zip")
    b = algo_class("ppo").load(tmp_path / "again.zip", device="cpu")
    assert parameters_sha256(a) == parameters_sha256(b)
    with torch.no_grad():
        next(b.policy.parameters()).view(-1)[0] += 1e-6
    assert parameters_sha256(a) != parameters_sha256(b)
