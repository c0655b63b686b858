# @package _global_
# The CPU budget probe's budget: 1M env steps (about 2-3.5 hours per run on the 2-core VM, two at once). With
# eval.at_checkpoints=true a checkpoint every 25k steps gives the fixed-pose test curve from which the
# smallest of {250k, 500k, 1M} that passes is read (conf/sweep/cpu_repro_budget.yaml).
budget:
  name: cpu_1m
  total_steps: 1_000_000
  rollout_steps: 3200  # one batch of the update regime (adadex.config.PPOConf)
  eval_episodes: 20
  checkpoint_every: 25_000
  log_every: 1
