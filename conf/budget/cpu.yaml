# @package _global_
# What 2 CPU cores do in about half an hour (2 ParallelEnv workers; wall time measured in docs/experiments.md).
budget:
  name: cpu
  total_steps: 100_000
  rollout_steps: 256
  eval_episodes: 20
  checkpoint_every: 20_000
  log_every: 1
