# @package _global_
# About half an hour on 2 shared CPU cores (1 in-process env at ~130-160 frames/s incl. PPO; measured, docs/experiments.md).
budget:
  name: cpu
  total_steps: 240_000
  rollout_steps: 3200  # one batch of the update regime (adadex.config.PPOConf)
  eval_episodes: 20
  checkpoint_every: 25_000
  log_every: 1
