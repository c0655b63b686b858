# @package _global_
# Beyond the paper: the edit search's budget (about 4-6 minutes per run on one CPU core at ~400 steps/s).
budget:
  name: search
  total_steps: 100_000
  rollout_steps: 256
  eval_episodes: 20
  checkpoint_every: 25_000
  log_every: 1
