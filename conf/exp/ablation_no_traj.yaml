# @package _global_
# Table II: no trajectory-following term, fixed initial pose.
defaults:
  - override /protocol: fixed

exp_name: ablation_no_traj
reward:
  use_traj: false
