"""Feature extractors for SB3 policies of the double-well env.

    from agents.features import PhaseGridFeatures
    model = PPO("MlpPolicy", venv, policy_kwargs=dict(
        features_extractor_class=PhaseGridFeatures,
        features_extractor_kwargs=dict(nodes=128, features=8)))

`PhaseGridFeatures` is tile coding (Sutton & Barto, ch. 9.5) with learned entries: one grid of
learned feature vectors over ``(x, v)`` per control phase of the env's zero-order hold, read by
bilinear interpolation, next to the raw observation. A policy of the env's control grid acts
once per hold interval, at one of ``control_steps_per_period`` forcing phases, so its input is
really ``(x, v)`` times a phase index; a dynamic-programming policy on that grid
([`analysis.optimal_control`][analysis.optimal_control]) changes its level on the scale of the DP's own grid
cells. An MLP on ``(x, v, cos, sin)`` does not resolve that scale (docs/optimal.md: 25-39% of
the levels exact for 6 k-538 k parameters); the grid does, at the cost of parameters that grow
with its resolution (``control_steps_per_period * nodes**2 * features``).

This module imports torch and SB3 (the ``train`` extra); nothing else in the kit imports it at
import time.
"""

from __future__ import annotations

import math

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from dwo_env.settings import CONTROL_STEPS_PER_PERIOD
from dwo_env.validation import check_int

__all__ = ["PhaseGridFeatures"]


class PhaseGridFeatures(BaseFeaturesExtractor):
    """Learned bilinear feature grids over ``(x, v)``, one per control phase, plus the raw
    ``x, v, cos, sin`` columns.

    The output, ``features + 4`` wide, is the interpolated feature vector of the state's slice
    followed by ``x, v, cos, sin``. The grid starts at zero (the policy then depends on the raw
    columns alone) and has ``control_steps_per_period * nodes**2 * features`` parameters.

    Parameters
    ----------
    observation_space : gymnasium.spaces.Box
        The env's observations, ``[x, v, cos(omega t), sin(omega t), ...]`` (both tasks' layouts
        start so); the columns after the fourth are not read.
    nodes : int
        Grid nodes per axis (>= 2).
    features : int
        Learned features per node (>= 1).
    x_range, v_range : (float, float)
        The grid's extent; a state outside it reads the nearest edge (clamped). The defaults are
        the DP's default grid ([`analysis.optimal_control.default_grid`][analysis.optimal_control.default_grid]).
    control_steps_per_period : int
        Phase slices: the slice of phase ``phi = atan2(sin, cos)`` is
        ``rint(mod(phi, 2 pi) * M / (2 pi)) mod M``, as
        [`analysis.optimal_control.slice_of`][analysis.optimal_control.slice_of] reads it.

    """

    def __init__(self, observation_space: gym.spaces.Box, nodes: int = 128, features: int = 8,
                 x_range: tuple[float, float] = (-1.8, 1.8), v_range: tuple[float, float] = (-1.5, 1.5),
                 control_steps_per_period: int = CONTROL_STEPS_PER_PERIOD):
        if not (isinstance(observation_space, gym.spaces.Box) and len(observation_space.shape) == 1
                and observation_space.shape[0] >= 4):
            raise ValueError(f"observation_space={observation_space!r}: allowed a 1-d Box of >= 4 columns "
                             "(x, v, cos, sin, ...)")
        nodes = check_int("nodes", nodes, low=2)
        features = check_int("features", features, low=1)
        control_steps_per_period = check_int("control_steps_per_period", control_steps_per_period, low=1)
        for name, (lo, hi) in (("x_range", x_range), ("v_range", v_range)):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"{name}={(lo, hi)!r}: allowed finite (low, high) with low < high")
        super().__init__(observation_space, features + 4)
        self.nodes, self.n_features, self.m = nodes, features, control_steps_per_period
        self.x_range, self.v_range = (float(x_range[0]), float(x_range[1])), (float(v_range[0]), float(v_range[1]))
        self.table = nn.Parameter(torch.zeros(self.m * self.nodes * self.nodes, self.n_features))

    def slice_index(self, obs: torch.Tensor) -> torch.Tensor:
        """The control phase slice of each row (int64)."""
        phi = torch.remainder(torch.atan2(obs[:, 3].double(), obs[:, 2].double()), 2 * math.pi)
        return torch.round(phi * self.m / (2 * math.pi)).long() % self.m

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        n = self.nodes
        k = self.slice_index(obs)
        gx = ((obs[:, 0] - self.x_range[0]) * ((n - 1) / (self.x_range[1] - self.x_range[0])))
        gv = ((obs[:, 1] - self.v_range[0]) * ((n - 1) / (self.v_range[1] - self.v_range[0])))
        gx, gv = gx.clamp(0.0, n - 1.0), gv.clamp(0.0, n - 1.0)
        i0 = gx.floor().long().clamp(max=n - 2)
        j0 = gv.floor().long().clamp(max=n - 2)
        fx, fv = (gx - i0).unsqueeze(1), (gv - j0).unsqueeze(1)
        base = (k * n + i0) * n + j0
        t = self.table
        f = ((1 - fx) * (1 - fv) * t[base] + fx * (1 - fv) * t[base + n]
             + (1 - fx) * fv * t[base + 1] + fx * fv * t[base + n + 1])
        return torch.cat([f, obs[:, :4]], dim=1)
