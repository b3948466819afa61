"""The env's default control grid and force bound, named once.

Every signature that takes one of these settings (the env's arguments in
[`dwo_env.settings`][dwo_env.settings], the closed-loop diagnostics of `analysis`, the optimal
control on the env's grid, the controllers and tunings of `agents`) defaults to these names, so
the diagnostics run on the env's grid unless told otherwise.
"""

__all__ = ["CONTROL_STEPS_PER_PERIOD", "SUBSTEPS", "STEPS_PER_PERIOD", "U_MAX", "X_BOUND", "V_BOUND"]

#: Control steps (policy calls, zero-order-hold intervals) per forcing period.
CONTROL_STEPS_PER_PERIOD = 20
#: RK4 steps per control step.
SUBSTEPS = 10
#: RK4 steps per forcing period: the env's grid (20 x 10), the diagnostics' default resolution.
STEPS_PER_PERIOD = CONTROL_STEPS_PER_PERIOD * SUBSTEPS
#: The force bound: the env applies ``u = U_MAX*a`` for the normalized action a in [-1, 1].
U_MAX = 0.1
#: Half-widths of the observation box in x and v (the env's termination bounds).
X_BOUND = 10.0
V_BOUND = 10.0
