# OGY at the paper's chaotic case (mu = 0.24, u_max = 0.1, the env's default grid: 20 control
# steps x 10 RK4 substeps per period), keyed like the other hyperparameter files.
# single: OGY.tune (python scripts/tune_ogy.py: seed 0, 32 starts, 500 periods; the unstable
#   orbits of period <= 2 screened at r = 0.1, R = 1000, the best three on radius x R): the
#   period-2 saddle (multipliers 21.4, 0.0136) at r = 0.03, R = 1000.
# all_upos: OGYLock.tune (OGY on the 8 unstable orbits of period <= 2 at once), radius by the
#   same rule.
DoubleWell-v0:
  mu: 0.24
  u_max: 0.1
  single:
    period: 2
    point: [-0.038492085366848255, -0.14472480227750442]
    radius: 0.03
    R: 1000.0
    saturate: "off"
  all_upos:
    max_period: 2
    radius: 0.02
    R: 1000.0
