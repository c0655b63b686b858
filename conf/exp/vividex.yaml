# @package _global_
# ViViDex baseline (Table I): trajectory-mapping reward, trained directly on randomised poses (sigma = 1).
defaults:
  - override /reward: mapping
  - override /curriculum: direct

exp_name: vividex
