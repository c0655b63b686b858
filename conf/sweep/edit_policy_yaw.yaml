# @package _global_
# Beyond the paper: the edit policy with grasp yaw (+exp=edit_policy_yaw) on all 8 Table I envs x 3 seeds
# at sigma = 1, 200k steps each (results to sweep "beyond"). ~20-25 min per run on one core of the 2-core VM with
# another job beside it: two at once, resumable.
#   python run.py -m +sweep=edit_policy_yaw
defaults:
  - override /budget: edit_policy_200k

sweep_name: beyond
hydra:
  sweeper:
    params:
      +exp: edit_policy_yaw
      env: mustard_pose1,mustard_pose2,bleach_pose1,bleach_pose2,cracker_pose1,cracker_pose2,sugar_pose1,sugar_pose2
      seed: range(3)
