# AdaDex skill library manifest (docs/skills.md describes every field).
# The three bleach-cleanser skills, executed by their trained edit policies (conf/sweep/skills_edit_policy.yaml;
# protocol --executor edit_policy reads edit_rule.npz beside each metrics.json under results_dir).
# runs_dir: where run.py writes checkpoints (its `runs_dir`, relative to the repo root unless
#   absolute; CLI --runs-dir or $ADADEX_SKILLS_ROOT override it). results_dir: run.py's `results_dir`.
# checkpoint: a trained policy (run directory holding checkpoint.pt, or the file), relative to
#   runs_dir unless absolute: run.py puts it at <runs_dir>/<sweep>/<exp>/<env>/seed_<k>/checkpoint.pt,
#   here the `skills` sweep (conf/sweep/skills.yaml: sweep_name skills, +exp=ours, seed 0), and its
#   metrics.json at <results_dir>/<same sub-path>/. It may be missing until the skill is trained.
# grasp_height: where along the standing bottle the hand closes, 0 = table, 1 = cap (project
#   choice): the offline selector gives each place an instruction names a height on the same scale
#   and picks the feasible skill nearest to it (docs/skills.md).
# success_rate: recorded test success (0..1) or null; null -> read metrics.json beside the checkpoint.
version: 1
object: bleach
runs_dir: runs
results_dir: results
skills:
  - name: bleach_bottom
    task: bleach_bottom
    checkpoint: skills/edit_policy/bleach_bottom/seed_0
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
    checkpoint: skills/edit_policy/bleach_upper_middle/seed_0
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
    checkpoint: skills/edit_policy/bleach_lying/seed_0
    reference: bleach_lying
    description: Grip a bottle lying on its side, turn it to stand upright, and raise it off the table.
    region: body
    grasp_height: null
    success_rate: null
    preconditions:
      object: bleach
      orientation: lying
