# @package _global_
# The learning check of the paper's method from scratch (docs/experiments.md, "Learning check"): one CPU
# sub-env, 2048-step batches (the update regime of adadex.config.PPOConf), a test of the deterministic and
# the sampling policy at every checkpoint (steps counted apart). 500k steps: about an hour per run with two
# runs at once on 2 cores [ours]; the check allows up to 2M.
budget:
  name: learning_check
  total_steps: 500_000
  rollout_steps: 2048
  eval_episodes: 20
  checkpoint_every: 50_000
  log_every: 1
eval:
  at_checkpoints: true
