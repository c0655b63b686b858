# @package _global_
# ViViDex baseline (Table I): trajectory-mapping reward, trained directly on randomised poses (sigma = 1).
defaults:
  - override /reward: mapping
  - override /protocol: direct

exp_name: vividex
