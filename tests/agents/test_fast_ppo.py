"""agents.fast_ppo.FastPPO: the same update as SB3's PPO.train, from the same state and rollout."""

import copy

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.fast_ppo import FastPPO, lean_supported
from agents.train import algo_class
from dwo_env.vector_env import make_sb3_vec_env

torch.set_num_threads(1)
KW = {"task": "jump", "mu": 0.05, "u_max": 0.1, "command_periods": 2, "max_periods": 5}

#: the action distributions FastPPO's lean update covers, and the loss options it must honour
CASES = {
    "diag_gaussian": dict(policy_kwargs=dict(net_arch=dict(pi=[16, 16], vf=[16, 16]))),
    "gsde_squashed": dict(use_sde=True, sde_sample_freq=4,
                          policy_kwargs=dict(log_std_init=-0.5, squash_output=True, net_arch=dict(pi=[16], vf=[16]))),
    "gsde_expln_shared_std": dict(use_sde=True, policy_kwargs=dict(
        use_expln=True, full_std=False, net_arch=dict(pi=[16], vf=[16]))),
    "value_clip_entropy_separate_extractors": dict(
        clip_range_vf=0.1, ent_coef=0.01, vf_coef=0.7, max_grad_norm=0.3,
        policy_kwargs=dict(share_features_extractor=False, activation_fn=torch.nn.ReLU, net_arch=[16])),
}


def _model(cls, case, n_envs=4, n_steps=32, batch_size=24, n_epochs=3, **extra):
    venv = make_sb3_vec_env(n_envs, seed=0, **KW)
    kw = dict(n_steps=n_steps, batch_size=batch_size, n_epochs=n_epochs, learning_rate=1e-3)
    kw.update(CASES[case] if case else {})
    kw.update(extra)
    return cls("MlpPolicy", venv, seed=0, device="cpu", **kw)


def _fresh_rollout(model):
    """Collect one rollout into the model's buffer (after a first learn, so Adam has state)."""
    model.learn(model.n_steps * model.n_envs)
    cb = CallbackList([])
    cb.init_callback(model)
    model.collect_rollouts(model.env, cb, model.rollout_buffer, model.n_steps)


def _both_updates(model):
    """Parameters and logged values after SB3's PPO.train and after FastPPO.train, each from the
    same snapshot (policy, optimizer, rollout buffer, numpy's global RNG)."""
    state = copy.deepcopy((model.policy.state_dict(), model.policy.optimizer.state_dict()))
    buf = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in model.rollout_buffer.__dict__.items()}
    rng = np.random.get_state()
    n_updates = model._n_updates
    out = {}
    for name, train in (("sb3", PPO.train), ("fast", FastPPO.train)):
        model.policy.load_state_dict(copy.deepcopy(state[0]))
        model.policy.optimizer.load_state_dict(copy.deepcopy(state[1]))
        model.rollout_buffer.__dict__.update({k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in buf.items()})
        np.random.set_state(rng)
        model._n_updates = n_updates
        train(model)
        out[name] = ([p.detach().clone() for p in model.policy.parameters()],
                     {k: float(v) for k, v in model.logger.name_to_value.items()})
    before = [p.detach().clone() for p in state[0].values()]
    return out, before


@pytest.mark.parametrize("case", sorted(CASES))
def test_same_update_as_sb3(case):
    """One FastPPO.train gives SB3's PPO.train's parameters (to float32 rounding: 1e-6 of the
    largest parameter, against updates of ~1e-3) and the same logged losses, for each covered
    distribution; the update is not a no-op."""
    model = _model(FastPPO, case)
    assert lean_supported(model)
    _fresh_rollout(model)
    out, before = _both_updates(model)
    (p_sb3, log_sb3), (p_fast, log_fast) = out["sb3"], out["fast"]
    scale = max(float(p.abs().max()) for p in p_sb3)
    moved = max(float((a - b).abs().max()) for a, b in zip(p_sb3, before))
    assert moved > 1e-4 * scale
    for a, b in zip(p_sb3, p_fast):
        torch.testing.assert_close(b, a, rtol=0, atol=1e-6 * scale)
    assert log_sb3.keys() == log_fast.keys()
    for k in log_sb3:
        assert log_fast[k] == pytest.approx(log_sb3[k], rel=1e-5, abs=1e-7), k


def test_target_kl_stops_where_sb3_stops():
    """With a tiny target_kl, SB3 stops an epoch early; FastPPO stops at the same minibatch
    (the same parameters and the same number of updates)."""
    model = _model(FastPPO, "diag_gaussian", target_kl=1e-5, learning_rate=3e-3)
    _fresh_rollout(model)
    out, _ = _both_updates(model)
    for a, b in zip(out["sb3"][0], out["fast"][0]):
        torch.testing.assert_close(b, a, rtol=0, atol=1e-6)
    assert out["sb3"][1]["train/n_updates"] == out["fast"][1]["train/n_updates"]


def test_training_is_bitwise_sb3s():
    """A short run of FastPPO ends at exactly SB3 PPO's parameters for the same seed (the
    same minibatches, the same arithmetic, in the same order): a pure speed-up."""
    params = []
    for cls in (PPO, FastPPO):
        model = _model(cls, "gsde_squashed")
        model.learn(3 * model.n_steps * model.n_envs)
        params.append([p.detach().clone() for p in model.policy.parameters()])
    for a, b in zip(*params):
        assert torch.equal(a, b)


def test_unsupported_spaces_fall_back_to_sb3():
    """A discrete action space is not covered: FastPPO.train is SB3's there."""
    models = []
    for cls in (FastPPO, PPO):  # one after the other: each seeds torch's global RNG when built
        venv = DummyVecEnv([lambda: gym.make("CartPole-v1")])
        models.append(cls("MlpPolicy", venv, n_steps=16, batch_size=8, n_epochs=1, seed=0, device="cpu"))
        assert lean_supported(models[-1]) is False
        models[-1].learn(32)
    model, ref = models
    for a, b in zip(ref.policy.parameters(), model.policy.parameters()):
        assert torch.equal(a, b)


def test_kit_trains_ppo_with_fastppo_and_saves_sb3_models(tmp_path):
    """agents.train uses FastPPO for "ppo"; its saved zip loads with SB3's PPO.load, predicting the same."""
    assert algo_class("ppo") is FastPPO
    model = _model(FastPPO, "gsde_squashed")
    model.learn(model.n_steps * model.n_envs)
    model.save(tmp_path / "m.zip")
    loaded = PPO.load(tmp_path / "m.zip", device="cpu")
    obs = np.random.default_rng(0).normal(size=(8, 5)).astype(np.float32)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0],
                                  model.predict(obs, deterministic=True)[0])
