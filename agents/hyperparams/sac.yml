# rl-zoo3 format, keyed by registered env ids (import dwo_env registers them); env_kwargs map 1:1
# to the env's arguments. agents/train.py reads DoubleWell-v0 for task suppress and
# DoubleWellJump-v0 for task jump; rl-zoo3 reads this file with
#   python -m rl_zoo3.train --algo sac --env DoubleWellJump-v0 --gym-packages dwo_env -conf agents/hyperparams/sac.yml
# SAC on the native vector env: 16 envs, one gradient step per vector step (16 transitions),
# so a run is limited by the updates (~2-3k env steps/s here), not by the env.
DoubleWell-v0: &suppress
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  learning_rate: !!float 3e-4
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.995
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    task: suppress
    mu: 0.24
    u_max: 0.1
    max_periods: 50
    effort_weight: 3.0

DoubleWellSuppress-v0: *suppress

# tuned for wall time on 2 cores (issue 19): SAC's cost is its gradient steps (one per vector
# step, overhead-bound at ~5 ms each here), so 64 envs take a quarter of the gradient steps per
# env step, with batch 512 and lr 1e-3 for the larger steps. Before: 16 envs, batch 256, lr 3e-4
# (the card of pretrained:jump_sac until issue 19: 1e6 steps in 317 s). Seeds 0-2, 1e6 steps,
# dwo train's periodic evaluation (--eval-freq 125000 --eval-n 16): 165 s (seed 0, the other
# core busy) to 246 s, met 1.00 from 3.75e5 steps on; the best models of seeds 0 and 1 beat the
# old card on return, RMS u, in_target, switch time and switching effort. pretrained:jump_sac is
# seed 1's, pretrained:jump_sac_hold a fine-tune of seed 0's (docs/agents.md).
DoubleWellJump-v0:
  n_envs: 64
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 1000000
  batch_size: 512
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    task: jump
    mu: 0.05
    u_max: 0.1
    max_periods: 50
    command_periods: 10
    shaping: true
    shaping_weight: 5.0
