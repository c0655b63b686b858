# AdaDex skill library manifest (docs/skills.md describes every field).
# The three bleach-cleanser skills of the paper's selection experiment (S1..S3).
# checkpoint: a trained policy written by run.py (file or run directory), relative to the repo
#   root unless absolute; it may be missing until the skill is trained.
# grasp_height: where along the standing bottle the hand closes, 0 = table, 1 = cap (project
#   choice, read by the offline selector to order "bottom" .. "top" requests).
# success_rate: recorded test success (0..1) or null; null -> read metrics.json beside the checkpoint.
version: 1
object: bleach
skills:
  - name: bleach_bottom
    task: bleach_bottom
    checkpoint: results/skills/ours/bleach_bottom/seed_0
    reference: bleach_bottom
    description: Grip an upright bottle low, near its base, and raise it off the table.
    region: bottom
    grasp_height: 0.2
    success_rate: null
    preconditions:
      object: bleach
      orientation: standing
  - name: bleach_upper_middle
    task: bleach_upper_middle
    checkpoint: results/skills/ours/bleach_upper_middle/seed_0
    reference: bleach_upper_middle
    description: Grip an upright bottle on the upper part of its body, below the cap, and raise it off the table.
    region: upper_middle
    grasp_height: 0.65
    success_rate: null
    preconditions:
      object: bleach
      orientation: standing
  - name: bleach_lying
    task: bleach_lying
    checkpoint: results/skills/ours/bleach_lying/seed_0
    reference: bleach_lying
    description: Grip a bottle lying on its side, turn it to stand upright, and raise it off the table.
    region: body
    grasp_height: null
    success_rate: null
    preconditions:
      object: bleach
      orientation: lying
