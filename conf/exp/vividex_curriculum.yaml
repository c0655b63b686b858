# @package _global_
# ViViDex + our curriculum (Table I).
defaults:
  - override /reward: mapping
  - override /curriculum: curriculum

exp_name: vividex_curriculum
