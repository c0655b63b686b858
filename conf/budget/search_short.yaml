# @package _global_
# Beyond the paper: a shorter edit search (50k steps, ~3 min on one free core); the searches converge by
# 20-50k steps (results/beyond curves), so the fixed-pose search and the six-env sweep use this one.
budget:
  name: search_short
  total_steps: 50_000
  rollout_steps: 256
  eval_episodes: 20
  checkpoint_every: 25_000
  log_every: 1
