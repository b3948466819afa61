"""agents.rollout: numpy_policy (the numpy forward of SB3 MLP policies) and fast_policy."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")


def _probe(space, n=256, seed=0):
    rng = np.random.default_rng(seed)
    hi = np.minimum(space.high, 2.0)
    return rng.uniform(-hi, hi, size=(n,) + space.shape).astype(np.float32)


def _scrambled(model, seed):
    """``model`` with random weights giving activations of order one (a fresh policy's action
    layer is nearly zero)."""
    import torch

    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.policy.parameters():
            scale = 1.5 / p.shape[1] ** 0.5 if p.ndim == 2 else 0.3
            p.copy_(scale * torch.randn(p.shape, generator=g))
    return model


def _models():
    import stable_baselines3 as sb3
    from torch import nn

    from dwo_env.vector_env import make_sb3_vec_env

    sup = make_sb3_vec_env(2, seed=0, task="suppress", max_periods=2)
    jump = make_sb3_vec_env(2, seed=0, task="jump", max_periods=2)
    yield "ppo", sb3.PPO("MlpPolicy", sup, seed=0, device="cpu", policy_kwargs={"log_std_init": -1.0})
    yield "ppo relu", sb3.PPO("MlpPolicy", sup, seed=1, device="cpu",
                              policy_kwargs={"activation_fn": nn.ReLU, "net_arch": [32, 16]})
    yield "ppo gsde squash", sb3.PPO("MlpPolicy", jump, seed=2, device="cpu", use_sde=True,
                                     policy_kwargs={"squash_output": True, "log_std_init": -0.5})
    from agents.nets import FastTanh

    yield "ppo gsde squash fast tanh", sb3.PPO("MlpPolicy", jump, seed=5, device="cpu", use_sde=True,
                                               policy_kwargs={"squash_output": True, "activation_fn": FastTanh})
    yield "sac", sb3.SAC("MlpPolicy", jump, seed=3, device="cpu", buffer_size=100,
                         policy_kwargs={"net_arch": [64, 64]})
    yield "td3", sb3.TD3("MlpPolicy", sup, seed=4, device="cpu", buffer_size=100)


def test_numpy_policy_matches_predict_to_float32_rounding():
    from agents.rollout import fast_policy, numpy_policy

    for i, (name, model) in enumerate(_models()):
        model = _scrambled(model, i)
        obs = _probe(model.observation_space)
        ref = model.predict(obs, deterministic=True)[0]
        f = numpy_policy(model)
        a = f(obs)
        assert a.shape == ref.shape and a.dtype == np.float32, name
        assert np.ptp(ref) > 0.05, name  # the probe is not degenerate
        np.testing.assert_allclose(a, ref, rtol=0, atol=1e-5, err_msg=name)
        assert np.all(np.abs(a) <= 1.0), name
        # one row at a time as well
        np.testing.assert_allclose(f(obs[0]), ref[:1], rtol=0, atol=1e-5, err_msg=name)
        assert fast_policy(model).__wrapped__ is model


def test_numpy_policy_refuses_what_it_cannot_run_and_fast_policy_falls_back():
    import stable_baselines3 as sb3
    from torch import nn

    from agents.rollout import fast_policy, numpy_policy
    from dwo_env.vector_env import make_sb3_vec_env

    venv = make_sb3_vec_env(2, seed=0, task="suppress", max_periods=2)
    silu = sb3.PPO("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs={"activation_fn": nn.SiLU})
    with pytest.raises(ValueError, match="SiLU"):
        numpy_policy(silu)
    sde = sb3.SAC("MlpPolicy", venv, seed=0, device="cpu", buffer_size=100, use_sde=True)
    with pytest.raises(ValueError, match="gSDE"):
        numpy_policy(sde)
    obs = _probe(silu.observation_space, 8)
    for model in (silu, sde):
        pol = fast_policy(model)  # falls back to predict
        np.testing.assert_array_equal(pol(obs), model.predict(obs, deterministic=True)[0])


def test_shipped_agent_scores_the_same_with_the_numpy_forward():
    """The numpy forward follows other float32 roundings (a chaotic closed loop diverges from
    predict's trajectory in detail) but the evaluation's statistics agree."""
    from agents import pretrained
    from agents.evaluate import evaluate, evaluation_kwargs
    from agents.rollout import numpy_policy

    model = pretrained.load("suppress")
    kw = {k: v for k, v in evaluation_kwargs(pretrained.env_kwargs("suppress")).items() if k != "task"}
    a = evaluate(model, "suppress", env_kwargs=kw, n=4, periods=150, transient=100)
    b = evaluate(numpy_policy(model), "suppress", env_kwargs=kw, n=4, periods=150, transient=100)
    assert a.metrics["regular"] == b.metrics["regular"]
    np.testing.assert_allclose(b.per_ic["u_rms"], a.per_ic["u_rms"], rtol=2e-2)
    np.testing.assert_allclose(b.per_ic["return"], a.per_ic["return"], rtol=2e-2)
    np.testing.assert_allclose(b.per_ic["lambda1"], a.per_ic["lambda1"], rtol=0.1, atol=5e-3)
