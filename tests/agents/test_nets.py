"""agents.nets.FastTanh: tanh by Eigen's float approximation, checked against float64 tanh."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")


def _grid():
    dense = np.linspace(-12.0, 12.0, 400_001, dtype=np.float32)
    tiny = np.float32([0.0, 1e-30, 1e-8, 3.999e-4, 4e-4, 4.001e-4, 1e-3])
    return np.concatenate([dense, tiny, -tiny, np.float32([7.9053111, 8.0, 1e4, 3e38])])


def test_fast_tanh_is_tanh_to_float32_accuracy():
    from agents.nets import fast_tanh

    x = _grid()
    y = fast_tanh(torch.from_numpy(x)).numpy()
    ref = np.tanh(x.astype(np.float64))
    assert y.dtype == np.float32 and y.shape == x.shape
    np.testing.assert_array_less(np.abs(y - ref), 3.5e-7)
    nz = x != 0
    np.testing.assert_array_less(np.abs(y[nz] - ref[nz]) / np.abs(ref[nz]), 3.5e-7)
    assert np.all(np.abs(y) <= 1.0)
    assert np.array_equal(y, -fast_tanh(torch.from_numpy(-x)).numpy())  # odd, exactly
    small = np.abs(x) < 4e-4  # returned as is, as Eigen does
    assert np.array_equal(y[small], x[small])
    big = np.abs(x) >= 7.9053111
    assert np.array_equal(y[big], np.sign(x[big]))


def test_fast_tanh_special_values():
    from agents.nets import fast_tanh

    x = torch.tensor([np.nan, np.inf, -np.inf, -0.0, 0.0], dtype=torch.float32)
    y = fast_tanh(x).numpy()
    assert np.isnan(y[0])  # NaN is not clamped to +-1
    assert y[1] == 1.0 and y[2] == -1.0
    assert y[3] == 0.0 and np.signbit(y[3]) and not np.signbit(y[4])
    assert fast_tanh(torch.empty(0, 3)).shape == (0, 3)


def test_fast_tanh_shapes_strides_and_other_dtypes():
    from agents.nets import fast_tanh

    g = torch.Generator().manual_seed(0)
    x = 3 * torch.randn(64, 48, generator=g)
    t = x.t()  # not contiguous
    assert not t.is_contiguous()
    assert torch.equal(fast_tanh(t), fast_tanh(t.contiguous()))
    assert torch.equal(fast_tanh(x[:, ::2]), fast_tanh(x[:, ::2].contiguous()))
    assert fast_tanh(x).shape == x.shape
    x64 = x.double()  # not float32: torch.tanh itself
    assert fast_tanh(x64).dtype == torch.float64 and torch.equal(fast_tanh(x64), torch.tanh(x64))


def test_fast_tanh_module_forward_and_gradient():
    from agents.nets import FastTanh, fast_tanh

    g = torch.Generator().manual_seed(1)
    x = (4 * torch.randn(512, 64, generator=g)).requires_grad_(True)
    w = torch.randn(512, 64, generator=g)
    act = FastTanh()
    y = act(x)
    assert y.requires_grad and torch.equal(y.detach(), fast_tanh(x))
    with torch.no_grad():  # the rollout path, without autograd
        assert torch.equal(act(x), y.detach())
    (y * w).sum().backward()
    # the gradient is tanh's, 1 - y^2 of FastTanh's own output, and so torch.tanh's to 3e-6
    expect = w * (1 - y.detach() ** 2)
    torch.testing.assert_close(x.grad, expect, rtol=0, atol=2e-6)
    x2 = x.detach().clone().requires_grad_(True)
    (torch.tanh(x2) * w).sum().backward()
    torch.testing.assert_close(x.grad, x2.grad, rtol=0, atol=3e-6)
    # and through a network with a parameter before it: the gradient reaches the weights
    lin = torch.nn.Linear(3, 8)
    torch.nn.Sequential(lin, FastTanh())(torch.randn(16, 3, generator=g)).sum().backward()
    assert lin.weight.grad is not None and torch.all(torch.isfinite(lin.weight.grad))


def test_a_fast_tanh_model_saves_loads_and_acts_the_same(tmp_path):
    sb3 = pytest.importorskip("stable_baselines3")
    from agents.nets import FastTanh
    from dwo_env.vector_env import make_sb3_vec_env

    venv = make_sb3_vec_env(2, seed=0, task="jump", max_periods=2)
    model = sb3.PPO("MlpPolicy", venv, seed=0, device="cpu", n_steps=8, batch_size=16, use_sde=True,
                    policy_kwargs={"activation_fn": FastTanh, "squash_output": True})
    model.learn(16)
    model.save(tmp_path / "m.zip")
    back = sb3.PPO.load(tmp_path / "m.zip", device="cpu")
    assert back.policy_kwargs["activation_fn"] is FastTanh
    assert sum(isinstance(m, FastTanh) for m in back.policy.modules()) == 4  # 2 + 2 hidden layers
    obs = np.random.default_rng(0).uniform(-1, 1, (32, 5)).astype(np.float32)
    assert np.array_equal(back.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])


def test_the_jump_entry_names_fast_tanh_as_its_activation():
    from agents.nets import FastTanh
    from agents.train import _policy_kwargs, load_hyperparams

    pk = _policy_kwargs(load_hyperparams("ppo", "jump")["policy_kwargs"])
    assert pk["activation_fn"] is FastTanh
