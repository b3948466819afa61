# rl-zoo3 format, keyed by registered env ids (import dwo_env registers them); env_kwargs map 1:1
# to the env's arguments. agents/train.py reads DoubleWell-v0 for task suppress and
# DoubleWellJump-v0 for task jump; rl-zoo3 reads this file with
#   python -m rl_zoo3.train --algo ppo --env DoubleWellJump-v0 --gym-packages dwo_env -conf agents/hyperparams/ppo.yml
# suppress: chaotic open loop at mu = 0.24; effort_weight 3 found by a small search (effort 0.5:
# RMS 0.012; 3: 0.0072 at gamma 0.99, 0.0065 at 0.995; 10: no regularization; 16 envs x 512 steps,
# batch 512, 10 epochs, lr 3e-4, 4e6 steps then).
# Tuned for wall time on 2 cores (issue 19, benchmarks/bench_train.py): 256 envs x 32 steps, batch
# 1024, 5 epochs, lr 1e-3 and gamma 0.98 met the criterion (>= 90% regular with RMS u <= 0.01 on the
# 32 held-out starts) for seeds 0-2 at 1.5e6, 1.5e6 and 1.25e6 steps (judged every 2.5e5); with
# gamma 0.995 (and 512 x 32, batch 4096, 4 epochs; or 256 x 32, batch 2048, or energy shaping 5)
# no start was regular by 1.5e6-2e6 steps (seed 0); lin_1e-3 missed it for seed 0 by 2e6.
# bench_train at load ~4: first pass 61.4, 58.2, 47.3 s of training (seeds 0-2), ~25k steps/s; the
# model after 2e6 steps (more margin for seeds 0 and 1: RMS u 0.0038, 0.0043) passes for seeds 0 and
# 1 but not 2 (regular 0.75; it passed at 1.25e6): `dwo train --eval-freq 250000` keeps best_model.zip.
DoubleWell-v0: &suppress
  n_envs: 256
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  n_steps: 32
  batch_size: 1024
  gae_lambda: 0.95
  gamma: 0.98
  n_epochs: 5
  ent_coef: 0.0
  learning_rate: !!float 1e-3
  clip_range: 0.2
  use_sde: False
  policy_kwargs: "dict(log_std_init=-1.0, net_arch=dict(pi=[64, 64], vf=[64, 64]))"
  env_kwargs:
    task: suppress
    mu: 0.24
    u_max: 0.1
    max_periods: 50
    effort_weight: 3.0

# jump: without gSDE PPO finds only the trap of leaning on the barrier; state-dependent
# exploration (gSDE) with the energy-based Melnikov shaping (weight 5) finds the energy pump
DoubleWellSuppress-v0: *suppress

# tuned for wall time on 2 cores (issue 19, benchmarks/bench_train.py): 256 envs x 32 steps,
# batch 2048, 5 epochs, lr 1e-3 run 4.3x the env-steps/s of the configuration before (16 envs x
# 512 steps, batch 512, 10 epochs, lr 3e-4, 2e6 steps; same run); the model after 1e6 steps met
# >= 99.6% of the switch commands within 5 periods for seeds 0-2 (first passing at 0.56e6-1e6).
# Not longer: at 1.5e6 seeds 0 and 1 had lost it again (met 0.10, 0.14); a linear decay
# (lin_1.5e-3) did not learn it by 1e6. dwo train's best_model.zip keeps the best anyway.
DoubleWellJump-v0:
  n_envs: 256
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_steps: 32
  batch_size: 2048
  gae_lambda: 0.95
  gamma: 0.99
  n_epochs: 5
  ent_coef: 0.0
  learning_rate: !!float 1e-3
  clip_range: 0.2
  use_sde: True
  sde_sample_freq: 4
  # squashed (tanh) actions: with plain clipping the effort penalty gives no gradient once the
  # mean leaves [-1, 1] and PPO keeps a chattering bang-bang hold
  policy_kwargs: "dict(log_std_init=-0.5, squash_output=True, net_arch=dict(pi=[64, 64], vf=[64, 64]))"
  env_kwargs:
    task: jump
    mu: 0.05
    u_max: 0.1
    max_periods: 50
    command_periods: 10
    shaping: true
    shaping_weight: 5.0
