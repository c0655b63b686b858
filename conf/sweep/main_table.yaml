# @package _global_
# Table I: ViViDex, ViViDex + curriculum, ours x 8 envs x 5 seeds (120 runs), tested at sigma = 1.
#   python run.py -m +sweep=main_table budget=cpu
sweep_name: main_table
hydra:
  sweeper:
    params:
      +exp: vividex,vividex_curriculum,ours
      env: mustard_pose1,mustard_pose2,bleach_pose1,bleach_pose2,cracker_pose1,cracker_pose2,sugar_pose1,sugar_pose2
      seed: range(5)
