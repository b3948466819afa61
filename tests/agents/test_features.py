"""agents.features.PhaseGridFeatures: the phase slice, the bilinear read-out, and a student with it."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from agents.features import PhaseGridFeatures
from agents.imitation import fit_actor, make_student
from analysis.optimal_control import slice_of

torch.set_num_threads(1)
SPACE = gym.spaces.Box(-np.inf, np.inf, (6,), np.float32)
KW = {"task": "suppress", "mu": 0.24, "u_max": 0.1}


def _obs(x, v, phase):
    x, v, phase = (np.asarray(a, np.float64) for a in np.broadcast_arrays(x, v, phase))
    return torch.as_tensor(np.stack([x, v, np.cos(phase), np.sin(phase), 0 * x, 0 * x], 1), dtype=torch.float32)


def test_slice_is_the_dps_slice():
    """The slice of the observed phase is analysis.optimal_control.slice_of's, at the env's control
    phases (slice centres, with float32 rounding) and at random phases away from the slice edges."""
    f = PhaseGridFeatures(SPACE, nodes=4, features=1)
    rng = np.random.default_rng(0)
    centres = 2 * np.pi * np.arange(-40, 60) / 20 + rng.normal(0, 1e-6, 100)
    edges = 2 * np.pi * (np.arange(20) + 0.5) / 20
    ph = rng.uniform(-10, 10, 2000)
    ph = ph[np.min(np.abs(np.mod(ph, 2 * np.pi)[:, None] - edges[None]), 1) > 1e-4]
    for p in (centres, ph):
        got = f.slice_index(_obs(0.0, 0.0, p)).numpy()
        np.testing.assert_array_equal(got, slice_of(p, 20))


def test_bilinear_readout_reproduces_a_linear_function_and_clamps():
    """Bilinear interpolation is exact for a function linear in (x, v): a table holding
    a + b x + c v at the nodes (slice-dependent a) returns it anywhere inside the grid; outside,
    the state reads the nearest edge. The raw x, v, cos, sin follow."""
    f = PhaseGridFeatures(SPACE, nodes=7, features=2, x_range=(-1.2, 1.8), v_range=(-1.0, 0.5))
    xs, vs = np.linspace(-1.2, 1.8, 7), np.linspace(-1.0, 0.5, 7)
    X, V = np.meshgrid(xs, vs, indexing="ij")
    tab = np.zeros((20, 7, 7, 2))
    for k in range(20):
        tab[k, :, :, 0] = 0.1 * k + 2.0 * X - 3.0 * V
        tab[k, :, :, 1] = -X * 0.5 + 1.0
    with torch.no_grad():
        f.table.copy_(torch.as_tensor(tab.reshape(-1, 2), dtype=torch.float32))
    rng = np.random.default_rng(1)
    x, v = rng.uniform(-1.2, 1.8, 500), rng.uniform(-1.0, 0.5, 500)
    k = rng.integers(0, 20, 500)
    out = f(_obs(x, v, 2 * np.pi * k / 20)).detach().numpy()
    assert out.shape == (500, 6)
    np.testing.assert_allclose(out[:, 0], 0.1 * k + 2.0 * x - 3.0 * v, atol=2e-5)
    np.testing.assert_allclose(out[:, 1], -0.5 * x + 1.0, atol=2e-5)
    np.testing.assert_allclose(out[:, 2], x, atol=1e-6)
    np.testing.assert_allclose(out[:, 4], np.cos(2 * np.pi * k / 20), atol=1e-6)
    far = f(_obs([5.0, -5.0], [9.0, -9.0], 0.0)).detach().numpy()
    np.testing.assert_allclose(far[:, 0], [2.0 * 1.8 - 3.0 * 0.5, 2.0 * -1.2 + 3.0], atol=2e-5)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="nodes"):
        PhaseGridFeatures(SPACE, nodes=1)
    with pytest.raises(ValueError, match="features"):
        PhaseGridFeatures(SPACE, features=0)
    with pytest.raises(ValueError, match="x_range"):
        PhaseGridFeatures(SPACE, x_range=(1.0, -1.0))
    with pytest.raises(ValueError, match="observation_space"):
        PhaseGridFeatures(gym.spaces.Box(-1, 1, (3,), np.float32))
    with pytest.raises(ValueError, match="phase_grid"):
        make_student("ppo", KW, phase_grid=128)
    with pytest.raises(TypeError, match="nodes"):  # not truncated to 96
        make_student("ppo", KW, phase_grid=(96.5, 4))
    model = make_student("ppo", KW, net_arch=(8,))
    with pytest.raises(ValueError, match="lr_schedule"):
        fit_actor(model, np.zeros((4, 6)), np.zeros(4), lr_schedule="linear")


def test_grid_student_fits_a_phase_checkerboard_that_an_mlp_of_its_head_does_not(tmp_path):
    """A label that flips between neighbouring cells of an 8 x 8 checkerboard and with the phase
    slice: the grid student (17 nodes, 4 features, an 8-wide head, cosine schedule) fits it; the
    same head on the raw observation does not. The saved zip loads (PPO.load finds the
    extractor class) and acts as the trained model."""
    from stable_baselines3 import PPO

    rng = np.random.default_rng(2)
    n = 30000
    x, v = rng.uniform(-1.8, 1.8, n), rng.uniform(-1.5, 1.5, n)
    k = rng.integers(0, 20, n)
    cx, cv = np.floor((x + 1.8) / 3.6 * 8), np.floor((v + 1.5) / 3.0 * 8)
    y = np.where((cx + cv + k) % 2 == 0, 0.5, -0.5)
    obs = _obs(x, v, 2 * np.pi * k / 20).numpy()
    # the cell centres, away from the edges where the interpolation blurs the flip
    xi, vi = (cx + 0.5) * 3.6 / 8 - 1.8, (cv + 0.5) * 3.0 / 8 - 1.5
    test = _obs(xi, vi, 2 * np.pi * k / 20).numpy()
    errs = {}
    for name, grid in (("grid", (17, 4)), ("mlp", None)):
        model = make_student("ppo", KW, net_arch=(8,), activation="relu", seed=0, phase_grid=grid)
        fit_actor(model, obs, y, epochs=20, batch_size=512, lr=1e-2, lr_schedule="cosine")
        a = model.predict(test, deterministic=True)[0].ravel()
        errs[name] = float(np.mean(np.abs(a - y)))
        if grid is not None:
            model.save(tmp_path / "g.zip")
            loaded = PPO.load(tmp_path / "g.zip", device="cpu")
            assert type(loaded.policy.features_extractor).__name__ == "PhaseGridFeatures"
            np.testing.assert_array_equal(loaded.predict(test, deterministic=True)[0], a[:, None])
    assert errs["grid"] < 0.1, errs
    assert errs["mlp"] > 0.35, errs
