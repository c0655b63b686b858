# @package _global_
# Beyond the paper: the pose-conditioned edit policy on all 8 Table I envs x 3 seeds at sigma = 1
# (results go to sweep "beyond", beside the edit search). ~1.3 h per run on one core: two at once, resumable.
#   python run.py -m +sweep=edit_policy
defaults:
  - override /budget: edit_policy

sweep_name: beyond
hydra:
  sweeper:
    params:
      +exp: edit_policy
      env: mustard_pose1,mustard_pose2,bleach_pose1,bleach_pose2,cracker_pose1,cracker_pose2,sugar_pose1,sugar_pose2
      seed: range(3)
