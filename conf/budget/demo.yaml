# @package _global_
# `make run`: a few minutes on 2 cores including evaluation.
budget:
  name: demo
  total_steps: 30_000
  rollout_steps: 256
  eval_episodes: 10
  checkpoint_every: 10_000
  log_every: 1
