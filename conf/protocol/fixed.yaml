# @package _global_
# The fixed-pose protocol of Table II: train and test at the demonstration's initial pose (sigma = 0).
defaults:
  - override /curriculum: fixed
eval:
  sigma: 0.0
