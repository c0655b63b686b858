# @package _global_
# The learning check of the paper's method from scratch (docs/experiments.md, "Learning
# check"): one CPU sub-env, 3,200-step batches (the update regime of adadex.config.PPOConf), a test of the
# deterministic and the sampling policy at every 50k checkpoint (steps counted apart). 2M steps, the check's
# ceiling: about 4-5 h per run with two runs at once on 2 cores [ours]; resumable (a cut run continues from
# its last checkpoint with the same command).
budget:
  name: learning_check
  total_steps: 2_000_000
  rollout_steps: 3200
  eval_episodes: 20
  checkpoint_every: 50_000
  log_every: 1
eval:
  at_checkpoints: true
