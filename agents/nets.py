"""Network pieces for the kit's SB3 policies: [`FastTanh`][agents.nets.FastTanh] (issue 19).

On this kit's machines (x86 without Intel's MKL fast paths), ``torch.tanh`` runs through MKL's
VML in its high-accuracy mode and costs about 450 us on a 2048 x 64 float32 minibatch, 25x a
ReLU. The jump PPO configuration (64 x 64 tanh networks, 2048-row minibatches, 5 epochs) spent
about a quarter of its training time there. ``FastTanh`` computes the same function with the
rational approximation that Eigen uses for float tanh (Eigen 3.4
``Eigen/src/Core/MathFunctionsImpl.h``, ``generic_fast_tanh_float``, and so TensorFlow and MLIR):

    tanh(x) ~ x * P(x^2) / Q(x^2),   x clamped to [-7.90531, 7.90531],   tanh(x) = x for |x| < 4e-4,

P of degree 6 and Q of degree 3 in x^2, evaluated by Horner in float32 without fused multiply-add,
in a numba loop that LLVM vectorizes (about 85 us on the same minibatch, 105 us per call with the
overhead). Its error against the float64 tanh is under 3.5e-7 absolute and relative everywhere
(tested; ``torch.tanh``'s: 3e-8), it is +-1 from the clamp on (``torch.tanh`` from |x| = 9.01), and
NaN stays NaN. The gradient is tanh's, ``1 - y^2`` of the output, through
``torch.ops.aten.tanh_backward`` (the kernel ``torch.tanh``'s autograd uses).

The results are not bitwise ``torch.tanh``'s, so a model trained with ``FastTanh`` is a different
run than one trained with ``nn.Tanh`` from the same seed; the same inputs give the same outputs on
every run (plain IEEE float32 operations in a fixed order). Other dtypes and devices fall back to
``torch.tanh``. [`agents.rollout.numpy_policy`][agents.rollout] runs it as ``np.tanh``.

In a hyperparameter file (``policy_kwargs`` is evaluated as rl-zoo3 does, which knows ``importlib``)::

    activation_fn=importlib.import_module('agents.nets').FastTanh
"""

from __future__ import annotations

import numpy as np
import torch
from numba import njit
from torch import nn

__all__ = ["FastTanh", "fast_tanh"]

_CLAMP = np.float32(7.90531110763549805)
_TINY = np.float32(0.0004)
# Eigen's monomial coefficients: numerator (odd, alpha_13 .. alpha_1), denominator (even, beta_6 .. beta_0)
_A13, _A11, _A9, _A7 = np.float32(-2.76076847742355e-16), np.float32(2.00018790482477e-13), \
    np.float32(-8.60467152213735e-11), np.float32(5.12229709037114e-08)
_A5, _A3, _A1 = np.float32(1.48572235717979e-05), np.float32(6.37261928875436e-04), np.float32(4.89352455891786e-03)
_B6, _B4, _B2, _B0 = np.float32(1.19825839466702e-06), np.float32(1.18534705686654e-04), \
    np.float32(2.26843463243900e-03), np.float32(4.89352518554385e-03)


@njit(cache=True, error_model="numpy")
def _tanh32(a, out):  # pragma: no cover - compiled
    for i in range(a.size):
        x = a[i]
        v = _CLAMP if x > _CLAMP else x  # comparisons with NaN are false: NaN passes through
        v = -_CLAMP if v < -_CLAMP else v
        v2 = v * v
        p = v2 * _A13 + _A11
        p = v2 * p + _A9
        p = v2 * p + _A7
        p = v2 * p + _A5
        p = v2 * p + _A3
        p = v2 * p + _A1
        p = v * p
        q = v2 * _B6 + _B4
        q = v2 * q + _B2
        q = v2 * q + _B0
        r = p / q
        out[i] = x if abs(x) < _TINY else r


def fast_tanh(x: torch.Tensor) -> torch.Tensor:
    """tanh of ``x`` by Eigen's float approximation (module docstring), without autograd: a new
    tensor; float32 CPU tensors through the numba kernel, anything else through ``torch.tanh``."""
    if x.dtype != torch.float32 or x.device.type != "cpu":
        return torch.tanh(x.detach())
    x = x.detach().contiguous()
    out = torch.empty_like(x)
    if x.numel():
        _tanh32(x.view(-1).numpy(), out.view(-1).numpy())
    return out


class _FastTanhFunction(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x):
        y = fast_tanh(x)
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx, grad):
        (y,) = ctx.saved_tensors
        return torch.ops.aten.tanh_backward(grad, y)


class FastTanh(nn.Module):
    """``nn.Tanh`` computed by [`fast_tanh`][agents.nets.fast_tanh] (the module docstring says
    how, how accurate, and why): a drop-in ``activation_fn`` for SB3 policies."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if torch.is_grad_enabled() and x.requires_grad:
            return _FastTanhFunction.apply(x)
        return fast_tanh(x)
