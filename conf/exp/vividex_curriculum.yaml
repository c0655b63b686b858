# @package _global_
# ViViDex + our curriculum (Table I).
defaults:
  - override /reward: mapping

exp_name: vividex_curriculum
