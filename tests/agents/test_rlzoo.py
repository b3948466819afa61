"""rl-zoo3 trains on the registered ids with the project's tuned hyperparameters (-conf)."""

import subprocess
import sys

import pytest
import yaml

pytest.importorskip("rl_zoo3")


# each run starts rl-zoo3 in a subprocess (~40-80 s on the shared 2-core machine): the jump id
# (whose hyperparameters rl-zoo3 could not pick before) runs by default, suppress behind expensive
@pytest.mark.parametrize("env_id,task", [
    ("DoubleWellJump-v0", "jump"),
    pytest.param("DoubleWell-v0", "suppress", marks=pytest.mark.expensive),
])
def test_rl_zoo3_trains_with_the_tuned_hyperparameters(tmp_path, env_id, task):
    import stable_baselines3 as sb3

    from agents.train import HYPERPARAMS_DIR, load_hyperparams

    conf = HYPERPARAMS_DIR / "ppo.yml"
    # a short run: n_timesteps and n_envs overridden (one rollout of 2 * n_steps steps)
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", env_id,
           "--gym-packages", "dwo_env", "-conf", str(conf), "-n", "300", "--eval-freq", "-1",
           "-f", str(tmp_path), "--seed", "0", "--hyperparams", "n_envs:2", "--vec-env", "dummy"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = tmp_path / "ppo" / f"{env_id}_1"
    model = sb3.PPO.load(run / f"{env_id}.zip", device="cpu")
    hp = load_hyperparams("ppo", task)
    assert model.n_steps == hp["n_steps"]
    assert model.gamma == hp["gamma"] == (0.99 if task == "jump" else 0.98)
    assert model.use_sde == hp["use_sde"] == (task == "jump")
    lr = hp["learning_rate"]
    if isinstance(lr, str):  # an rl-zoo3 linear schedule, lin_<initial>
        assert lr.startswith("lin_")
        assert model.lr_schedule(1.0) == pytest.approx(float(lr[4:])) and model.lr_schedule(0.0) == 0
    else:
        assert model.lr_schedule(1.0) == model.lr_schedule(0.0) == lr
    assert model.policy_kwargs["log_std_init"] == (-0.5 if task == "jump" else -1.0)
    # the yml's activation and fused Adam reach rl-zoo3's model (its policy_kwargs eval knows nn
    # and importlib)
    import torch

    from agents.nets import FastTanh

    assert model.policy_kwargs.get("activation_fn", torch.nn.Tanh) is (FastTanh if task == "jump"
                                                                        else torch.nn.ReLU)
    assert any(isinstance(m, FastTanh if task == "jump" else torch.nn.ReLU) for m in model.policy.modules())
    opt = model.policy.optimizer
    assert opt.defaults["fused"] is True and opt.defaults["eps"] == 1e-5
    if task == "jump":
        assert model.sde_sample_freq == hp["sde_sample_freq"] == 4
        assert model.policy_kwargs["squash_output"] is True
    assert model.batch_size == hp["batch_size"] and model.n_epochs == hp["n_epochs"]
    assert model.observation_space.shape == ((5,) if task == "jump" else (6,))
    # and the env was made with the file's env_kwargs (rl-zoo3's saved config; it writes an
    # OrderedDict with python tags, read back as rl-zoo3's enjoy does)
    saved = dict(yaml.load((run / env_id / "config.yml").read_text(), Loader=yaml.UnsafeLoader))
    assert saved["env_kwargs"] == hp["env_kwargs"]
    assert saved["n_envs"] == 2 and saved["gamma"] == hp["gamma"]


def test_agents_zoo_gives_the_evaluation_env_the_yaml_env_kwargs(tmp_path):
    # rl-zoo3 2.9 alone builds its EvalCallback env from --eval-env-kwargs only (mu = 0.24 here);
    # agents.zoo gives it the file's env_kwargs, as it does for --env-kwargs
    import argparse

    from rl_zoo3.exp_manager import ExperimentManager
    from stable_baselines3.common.callbacks import EvalCallback

    import dwo_env  # noqa: F401  (registers the ids)
    from agents.train import HYPERPARAMS_DIR, load_hyperparams
    from agents.zoo import eval_env_from_yaml

    eval_env_from_yaml()
    eval_env_from_yaml()  # idempotent
    hp = load_hyperparams("ppo", "jump")
    for eval_kwargs, mu in ((None, hp["env_kwargs"]["mu"]), ({"task": "jump", "mu": 0.3}, 0.3)):
        exp = ExperimentManager(argparse.Namespace(), "ppo", "DoubleWellJump-v0", str(tmp_path / "logs"),
                                config=str(HYPERPARAMS_DIR / "ppo.yml"), eval_freq=100, n_timesteps=64,
                                hyperparams={"n_envs": 1, "batch_size": 32}, eval_env_kwargs=eval_kwargs,
                                verbose=0)  # batch = one rollout of 1 env x n_steps 32
        exp.setup_experiment()
        (cb,) = [c for c in exp.callbacks if isinstance(c, EvalCallback)]
        settings = cb.eval_env.get_attr("settings")[0]
        assert settings.params.mu == mu  # an explicit --eval-env-kwargs still wins
        if eval_kwargs is None:
            assert exp.eval_env_kwargs == hp["env_kwargs"]
            assert settings.task == "jump" and settings.u_max == hp["env_kwargs"]["u_max"]
