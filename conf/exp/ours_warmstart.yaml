# @package _global_
# Beyond the paper: ours (trajectory-following reward + curriculum) started from a behaviour-cloned
# policy of the reference's noisy open-loop replays (adadex.rl.warmstart; the replay steps count).
# The PPO settings below are project choices for fine-tuning a cloned policy (docs/experiments.md,
# "Warm start"): little exploration noise (std ~0.2 of the action bounds, as the replays' noise), a small
# learning rate, a KL stop and scaled rewards (without them PPO undid the cloned grasp within 3 updates),
# and the cloning loss kept as an anchor (DAPG-style; without it the grasp decayed to 0 % within 40k steps
# on mustard_pose1).

algo:
  warmstart_episodes: 20
  warmstart_epochs: 100
  init_log_std: -1.6
  lr: 3.0e-5
  target_kl: 0.02
  reward_scale: 0.02
  warmstart_bc_coef: 1.0
  # the update it was tuned and tested with (before the from-scratch regime of adadex.config.PPOConf):
  # TanhNormal (the cloning regresses tanh of the mean), one gradient clip, gamma 0.99, lambda 0.95
  # (its 8 epochs x 8 minibatches and warmstart_noise 0.2 are the defaults)
  action_dist: tanh_normal
  grad_clip: joint
  gamma: 0.99
  lmbda: 0.95

exp_name: ours_warmstart
