# @package _global_
# Table II reference row: full reward, fixed initial pose (train and test at sigma = 0).
defaults:
  - override /protocol: fixed

exp_name: ablation_full
