# @package _global_
# Curriculum figure: ours with zeta = 0.8 (grid adadex.curriculum.ZETA_GRID).
defaults:
  - override /reward: following
  - override /curriculum: curriculum

exp_name: zeta_0.8
curriculum:
  zeta: 0.8
