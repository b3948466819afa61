import math
import pickle

import numpy as np
import pytest

from dwo_env import OscillatorParams
from dwo_env.params import FIELDS, require_double_well


def test_defaults_are_the_papers_case():
    P = OscillatorParams()
    assert (P.alpha, P.p, P.q, P.delta, P.gamma, P.mu, P.omega) == (0.1, 0.5, 2.5, -2.0, 2.5, 0.24, 1.1)


def test_gamma_defaults_to_q_and_can_be_set():
    assert OscillatorParams(q=3.0).gamma == 3.0
    assert OscillatorParams(q=3.0, gamma=1.0).gamma == 1.0


def test_frozen_and_replace_validates():
    P = OscillatorParams()
    with pytest.raises(AttributeError, match="mu"):
        P.mu = 0.3
    assert P.mu == 0.24
    assert P.replace(mu=0.3).mu == 0.3
    with pytest.raises(ValueError, match="omega"):
        P.replace(omega=-1.0)
    with pytest.raises(ValueError, match="unknown"):
        P.replace(muu=1.0)


def test_as_array_packs_fields_in_order():
    P = OscillatorParams(alpha=0.2, p=1.0, q=4.0, delta=-1.0, gamma=1.0, mu=0.3, omega=1.2)
    np.testing.assert_array_equal(P.as_array(), [0.2, 1.0, 4.0, -1.0, 1.0, 0.3, 1.2])
    assert P.as_array().dtype == np.float64
    assert FIELDS == ("alpha", "p", "q", "delta", "gamma", "mu", "omega")


@pytest.mark.parametrize("field", FIELDS)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_rejected_naming_field(field, bad):
    with pytest.raises(ValueError, match=field):
        OscillatorParams(**{field: bad})


@pytest.mark.parametrize("field,bad", [("alpha", -0.1), ("p", -0.5), ("q", 0.5), ("omega", 0.0),
                                       ("omega", -1.0), ("mu", -0.1)])
def test_out_of_range_rejected_with_range(field, bad):
    with pytest.raises(ValueError, match=rf"{field}=.*allowed"):
        OscillatorParams(**{field: bad})


def test_non_number_rejected():
    with pytest.raises(TypeError, match="alpha"):
        OscillatorParams(alpha="abc")


def test_single_well_is_allowed_but_melnikov_scales_refuse_it():
    P = OscillatorParams(delta=1.0, gamma=0.0, p=1.0, q=2.0)
    assert not P.is_double_well
    with pytest.raises(ValueError, match="delta"):
        P.x_max
    with pytest.raises(ValueError, match="q"):
        require_double_well(OscillatorParams(q=2.0))
    with pytest.raises(ValueError, match="gamma"):
        require_double_well(OscillatorParams(gamma=-1.0))


def test_scales_of_papers_case():
    P = OscillatorParams()
    assert P.x_max == pytest.approx(1.0)
    assert P.well_bottom == pytest.approx((2 / 2.5) ** 2)
    # the potential's minimum sits at the well bottom, the saddle at 0
    x = np.linspace(0.01, 1.5, 10001)
    assert x[np.argmin(P.potential(x))] == pytest.approx(P.well_bottom, abs=2e-4)
    assert P.energy(P.x_max, 0.0) == pytest.approx(0.0, abs=1e-14)


def test_pickle_roundtrip():
    P = OscillatorParams(mu=0.3)
    assert pickle.loads(pickle.dumps(P)) == P


# ------------------------------------------------------------------ issue 13: types, edges
@pytest.mark.parametrize("field", FIELDS)
@pytest.mark.parametrize("bad", [True, np.bool_(False), "0.5", 1j, [0.5], object()])
def test_wrong_types_rejected_naming_field(field, bad):
    with pytest.raises(TypeError, match=rf"^{field}=.* must be a real number"):
        OscillatorParams(**{field: bad})


def test_numpy_scalars_and_zero_d_arrays_are_numbers():
    P = OscillatorParams(mu=np.float32(0.25), omega=np.int64(2), alpha=np.array(0.2))
    assert (P.mu, P.omega, P.alpha) == (0.25, 2.0, 0.2)
    assert all(type(getattr(P, f)) is float for f in FIELDS)


@pytest.mark.parametrize("q,delta", [(2.000001, -3.0), (2.000001, -1.0), (2.0001, -2.5), (2.01, -50.0)])
def test_scales_near_q_two_are_log_safe(q, delta):
    # x_max = (-delta*q/(2*gamma))^(1/(q-2)) overflowed with OverflowError (issue 13)
    P = OscillatorParams(q=q, delta=delta)
    ln_xmax = math.log(-delta / 2.0) / (q - 2.0)
    ln_xb = math.log(-delta / q) / (q - 2.0)
    assert math.isclose(P.log_x_max, ln_xmax, rel_tol=1e-9)
    assert math.isclose(P.log_well_bottom, ln_xb, rel_tol=1e-9)
    for val, ln in ((P.x_max, ln_xmax), (P.well_bottom, ln_xb)):
        if ln > 709.8:
            assert val == math.inf
        elif ln < -745.2:
            assert val == 0.0
        else:
            assert math.isclose(val, math.exp(ln), rel_tol=1e-6)


def test_natural_frequency_of_the_paper_case():
    # Omega^2 = -delta*(1 + q(q-1)/2) = 2*(1 + 1.875)
    assert math.isclose(OscillatorParams().natural_frequency, math.sqrt(5.75), rel_tol=1e-15)
    # single well: sqrt(|delta| + |gamma|*(q-1))
    assert OscillatorParams(delta=1.0, gamma=2.0, q=3.0).natural_frequency == math.sqrt(5.0)
