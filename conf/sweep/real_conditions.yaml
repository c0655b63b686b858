# @package _global_
# Beyond the paper, under a real robot's conditions: the edit policy with grasp yaw (+exp=edit_policy_yaw) on the 8
# Table I envs x 5 seeds at sigma = 1, 200k steps each (results/real_conditions/, read by `make tables`:
# real_conditions.md, adadex.analysis.real_conditions). The robot starts at the pre-approach start (start=preapproach:
# no pose of the range redrawn, start violations counted), the policy reads a pose estimate (edit_policy.
# pose_estimate_noise, 5 mm / 3 deg), and each run is tested once on 100 poses of the final split (eval.pose_split=
# final: poses no development step used) with the 2 s hold. Resumable runs, two at once on the 2-core VM:
#   python run.py -m +sweep=real_conditions hydra/launcher=local_parallel
# and the baselines on the same poses:
#   python -m adadex.rl.baselines --policy zero|random +sweep=real_conditions +exp=edit_policy_yaw env=<env> seed=<k>
defaults:
  - override /budget: edit_policy_200k
  - override /start: preapproach

sweep_name: real_conditions
eval:
  pose_split: final
  episodes: 100  # test poses per seed [ours]
hydra:
  sweeper:
    params:
      +exp: edit_policy_yaw
      env: mustard_pose1,mustard_pose2,bleach_pose1,bleach_pose2,cracker_pose1,cracker_pose2,sugar_pose1,sugar_pose2
      seed: range(5)
