# @package _global_
# Curriculum figure: ours with zeta = 0.6 (grid adadex.curriculum.ZETA_GRID).

exp_name: zeta_0.6
curriculum:
  zeta: 0.6
