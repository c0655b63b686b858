# @package _global_
# Table II: full reward and the three ablations x 8 envs x 5 seeds (160 runs), fixed initial pose
# (the ablation presets train and test at sigma = 0).
sweep_name: ablation_table
hydra:
  sweeper:
    params:
      +exp: ablation_full,ablation_no_traj,ablation_no_contact,ablation_no_height
      env: mustard_pose1,mustard_pose2,bleach_pose1,bleach_pose2,cracker_pose1,cracker_pose2,sugar_pose1,sugar_pose2
      seed: range(5)
