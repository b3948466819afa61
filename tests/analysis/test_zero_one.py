"""0-1 test for chaos: maps with known behaviour and the paper's two trial points."""

import numpy as np
import pytest

from dwo_env import OscillatorParams
from analysis.zero_one import zero_one_section, zero_one_test

PAPER = OscillatorParams()


def _logistic(r, n=3000, z=0.3):
    out = np.empty(n)
    for i in range(n):
        z = r * z * (1 - z)
        out[i] = z
    return out[200:]


def test_logistic_map():
    assert zero_one_test(_logistic(4.0)) > 0.9      # chaotic
    assert abs(zero_one_test(_logistic(3.5))) < 0.1  # period 4
    assert abs(zero_one_test(_logistic(3.2))) < 0.1  # period 2


def test_quasi_periodic_and_constant_series():
    j = np.arange(2000)
    assert abs(zero_one_test(np.cos(j * np.sqrt(2)) + 0.5 * np.cos(j * np.sqrt(3)))) < 0.15
    assert zero_one_test(np.full(500, 0.64)) == 0.0
    # a constant series plus rounding noise is still "regular" (not diffusion)
    assert zero_one_test(0.64 + 1e-15 * np.random.default_rng(0).standard_normal(500)) == 0.0


def test_paper_points_on_the_stroboscopic_section():
    assert zero_one_section(PAPER.replace(mu=0.05), 0.45, 0.1, 300, 1000) < 0.1
    assert zero_one_section(PAPER.replace(mu=0.24), 0.45, 0.1, 300, 1500) > 0.9


def test_return_kc_and_reproducibility():
    k, c, kc = zero_one_test(_logistic(4.0), n_c=20, return_kc=True, seed=1)
    assert c.shape == kc.shape == (20,) and np.all((c > np.pi / 5) & (c < 4 * np.pi / 5))
    assert k == np.median(kc) == zero_one_test(_logistic(4.0), n_c=20, seed=1)


@pytest.mark.parametrize("kw,match", [({"phi": np.zeros(10)}, "N >= 50"), ({"n_cut": 1}, "n_cut"),
                                      ({"c_range": (0.0, 1.0)}, "c_range"), ({"n_c": 0}, "n_c")])
def test_bad_inputs(kw, match):
    args = dict(phi=_logistic(4.0))
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        zero_one_test(**args)
    with pytest.raises(ValueError, match="observable"):
        zero_one_section(PAPER, 0.45, 0.1, 1, 100, observable="e")
