# @package _global_
# Table II: no trajectory-following term, fixed initial pose.
defaults:
  - override /reward: following
  - override /curriculum: fixed

exp_name: ablation_no_traj
reward:
  use_traj: false
eval:
  sigma: 0.0
