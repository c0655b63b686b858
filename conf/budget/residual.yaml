# @package _global_
# Beyond the paper: PPO fine-tuning around a searched reference (+exp=residual_edit_oc), ~6 min on one core.
budget:
  name: residual
  total_steps: 60_000
  rollout_steps: 256
  eval_episodes: 20
  checkpoint_every: 20_000
  log_every: 1
