# @package _global_
# Beyond the paper: demo_edit (CEM over one edit of the reference, fixed pose), but the final test uses
# the generation mean that scored best on the held-out poses instead of the last CEM mean: a marginal
# grasp can fall off a cliff in the last generation (sugar_pose1 seed 1: 90 % held-out at generation 13,
# 0 % at 14). At sigma = 0 (this preset) every episode is the same deterministic case, so the held-out
# selection picks on the test case itself (tables tag it [s]); at sigma > 0 the seeds are disjoint.
defaults:
  - override /algo: edit_search
  - override /protocol: fixed

exp_name: demo_edit_best
search:
  object_centric: false
  select: best_heldout
