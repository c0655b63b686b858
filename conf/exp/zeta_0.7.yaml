# @package _global_
# Curriculum figure: ours with zeta = 0.7 (grid adadex.curriculum.ZETA_GRID).

exp_name: zeta_0.7
curriculum:
  zeta: 0.7
