# @package _global_
# Beyond the paper: the object-centric edit search on the other six Table I envs (one seed each),
# so every Table I env has a searched-edit number beside the paper's (results go to sweep "beyond").
#   python run.py -m +sweep=beyond_envs budget=search
sweep_name: beyond
hydra:
  sweeper:
    params:
      +exp: demo_edit_oc
      env: mustard_pose2,bleach_pose1,bleach_pose2,cracker_pose1,cracker_pose2,sugar_pose2
      seed: "0"
