# @package _global_
# AdaDexGrasp (ours): trajectory-following reward + sigma/zeta curriculum, tested at sigma = 1.
defaults:
  - override /reward: following
  - override /curriculum: curriculum

exp_name: ours
