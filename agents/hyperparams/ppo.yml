# rl-zoo3 format, keyed by registered env ids (import dwo_env registers them); env_kwargs map 1:1
# to the env's arguments. agents/train.py reads DoubleWell-v0 for task suppress and
# DoubleWellJump-v0 for task jump; rl-zoo3 reads this file with
#   python -m rl_zoo3.train --algo ppo --env DoubleWellJump-v0 --gym-packages dwo_env -conf agents/hyperparams/ppo.yml
# suppress: chaotic open loop at mu = 0.24; effort_weight 3 found by a small search (effort 0.5:
# RMS 0.012; 3: 0.0072 at gamma 0.99, 0.0065 at 0.995; 10: no regularization; 16 envs x 512 steps,
# batch 512, 10 epochs, lr 3e-4, 4e6 steps then).
# Tuned for wall time on 2 cores (issue 19, benchmarks/bench_train.py), first: 256 envs x 32 steps,
# batch 1024, 5 epochs, lr 1e-3 and gamma 0.98 met the criterion (>= 90% regular with RMS u <= 0.01 on the
# 32 held-out starts) for seeds 0-2 at 1.5e6, 1.5e6 and 1.25e6 steps (47-61 s at ~25k steps/s, load ~4),
# but seed 2's model after 2e6 steps failed it (regular 0.75); gamma 0.995 learned nothing by 2e6.
# Second (this entry): the update is compute-bound (per 1024-row minibatch of the 64x64 tanh nets on
# one core: forward 1.8 ms, of which the tanh 1 ms; backward 1.8 ms; SB3's Adam 1.1 ms), so ReLU
# hidden units (torch's tanh costs 20x a ReLU here), torch's fused Adam (the same update in one
# kernel, 0.45 ms; on CPU from torch 2.4, the kit installs 2.13; eps 1e-5 is SB3's PPO default,
# restated because optimizer_kwargs replaces it),
# 3 epochs and lr 'lin_2e-3'. Seeds 0-2 first passed at 7.5e5, 7.5e5, 1e6 steps (15, 13, 16 s of
# training at 53-61k steps/s, load ~1) and every check after but one (seed 1 at 1.5e6: RMS u
# 0.0107); final RMS u 0.0043, 0.0062, 0.0053 (returns -195, -287, -236; the first tuning's final
# models: 0.0038, 0.0043 and a fail; the card before issue 19: 0.0071). Measured and not taken:
# 5 epochs with 'lin_1.5e-3' (first passes 13-25 s at ~33k steps/s, final RMS u 0.0041-0.0049);
# batch 2048 with 'lin_2e-3' (~45k steps/s, first passes 15-27 s, final RMS u 0.0049-0.0068);
# seed 0 only: tanh with batch 2048 and lr 2e-3 (first pass at 1e6 steps, 28 s; with 'lin_2e-3'
# seed 0 failed); smaller tanh nets (32x32, run with Adam's eps 1e-8 by mistake: RMS u above 0.01 at 2e6; 48x48: first pass at 1.5e6,
# 46 s); tanh with batch 4096 or with 4 epochs (RMS u still ~0.012 at 2.5e6).
# Final quality against the card (issue 19, docs/agents.md: seed 0, 2e6 steps, one change at a
# time): this entry's models spend more force than the card's (RMS u 0.0043 / 0.0062 / 0.0053 for
# seeds 0-2 against 0.0037) at the same return (-195 / -287 / -236 against -212); 4e6 steps, tanh,
# 4 or 5 epochs, lr 1e-3 or lin_1e-3, eps 1e-8, log_std_init -2, a 128x128 actor, gae_lambda 0.98,
# SiLU, gamma 0.99 and clip_range 0.1 were all worse on seed 0 (RMS u 0.0051-0.022), n_steps 64
# with batch 2048 and batch 512 the same (0.0044, 0.0042). Only the tanh, 5-epoch family reaches
# the card (the first tuning with lin_2e-3: 0.0035) at ~33k steps/s, and its seed 2 failed after
# 2e6 steps (with the fused Adam).
# Over seeds 0-7: this entry passes 8/8 (median return -279, median RMS u 0.0064), the first
# tuning 7/8 (-306, 0.0054): the card is the best of the first tuning's 8 seeds.
# The shipped suppress card is this entry's seed 0 trained 4e6 steps with dwo train's periodic
# evaluation (--eval-freq 125000 --eval-n 16): its best_model.zip (step 2,375,168; RMS u 0.00382,
# return -196, inside the first tuning's card's intervals on every metric; the final model: 0.0062;
# seed 1's best_model: 0.0060). dwo reproduce suppress rebuilds it to the digit.
DoubleWell-v0: &suppress
  n_envs: 256
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  n_steps: 32
  batch_size: 1024
  gae_lambda: 0.95
  gamma: 0.98
  n_epochs: 3
  ent_coef: 0.0
  learning_rate: lin_2e-3
  clip_range: 0.2
  use_sde: False
  policy_kwargs: "dict(log_std_init=-1.0, activation_fn=nn.ReLU, net_arch=dict(pi=[64, 64], vf=[64, 64]), optimizer_kwargs=dict(eps=1e-5, fused=True))"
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
# Second tuning: torch's fused Adam (the same update in one kernel; eps 1e-5 restated, SB3's PPO
# default). Seeds 0-2 first passed at 1e6, 6.25e5, 5e5 steps (37, 20, 17 s, judged every 1.25e5;
# load ~1) and their final models pass. ReLU hidden units (as for suppress) learned it sooner
# (3.75e5-6.25e5 steps, 8-16 s, ~40k steps/s) but lost it again: seed 1's final model met 0.14 at
# lr 1e-3, seed 2's 0.15 at 'lin_1e-3'; at lr 5e-4 seed 0 met 0.53 at 1e6 steps and first passed 8k steps later.
# 3 epochs (as suppress, ~45-50k steps/s): no seed passed by 1e6 steps; in 2e6, seed 0 passed once
# (at 1.25e6) and lost it again, seed 1 never passed. 32x32 nets (56-69k steps/s): in 1e6 steps
# with lr 1e-3 seed 1 passed once and no seed's final model passed; in 2e6 with 'lin_1.5e-3' all
# three passed (at 7.5e5, 7.5e5, 1.25e6 steps; 14, 11, 18 s) but seed 0 lost it at 1e6 and for
# good (met 0.05-0.11 after; the same with target_kl 0.03). Against the card (old configuration,
# 2e6 steps: met 1.00, switch 1.55 periods, return 7721), this entry's final models, seeds 0-2: met
# 0.9975-0.9994, switch 1.75-2.25, return 6586-7679; seed 0 over 2e6 steps: met 0.51 at lr 1e-3,
# 0.35 at lin_1e-3, 0.03 at lin_2e-3.
# 48x48 nets: seeds 0-2 all pass (met 0.9975-1.00, switch 1.75-2.35) but at 41-44k steps/s
# against this entry's 40-43k in the same session: the per-minibatch work, not the width, sets it.
# Third tuning: agents.nets.FastTanh for the hidden units (tanh by Eigen's float rational
# approximation, within 3.5e-7 of tanh; torch.tanh goes through MKL's VML here and cost about
# 450 us per 2048x64 minibatch against FastTanh's ~100 us and a ReLU's 17 us). The whole training
# ran 44-46k -> 55-56k steps/s (same session, three alternating runs each, load ~1), and 50.0k ->
# 58.0k in one bench_train run. Seeds 0-2 first passed at 8.75e5, 6.25e5 and 6.25e5 steps (14.7,
# 10.5, 10.6 s at 59k steps/s) and their final models pass (met 0.998-1.00); with torch's tanh
# (bench_train's earlier runs) 5e5-1e6 steps.
# The shipped jump card is two runs of this entry before FastTanh (torch's tanh; the same recipe
# with FastTanh, seeds 0-11 and 11 fine-tunes, did not match it: docs/agents.md): seed 6 over 2e6 steps with dwo
# train's periodic evaluation (--eval-freq 62500 --eval-n 16), then --init-model its best_model.zip
# with --params learning_rate:lin_3e-4 --timesteps 1e6 and the same evaluation; that run's
# best_model.zip beats the card before issue 19 on return, RMS u, switch time and effort and
# in_target. dwo reproduce jump retrains both runs.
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
  policy_kwargs: "dict(log_std_init=-0.5, squash_output=True, activation_fn=importlib.import_module('agents.nets').FastTanh, net_arch=dict(pi=[64, 64], vf=[64, 64]), optimizer_kwargs=dict(eps=1e-5, fused=True))"
  env_kwargs:
    task: jump
    mu: 0.05
    u_max: 0.1
    max_periods: 50
    command_periods: 10
    shaping: true
    shaping_weight: 5.0
