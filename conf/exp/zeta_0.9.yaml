# @package _global_
# Curriculum figure: ours with zeta = 0.9 (grid adadex.curriculum.ZETA_GRID).

exp_name: zeta_0.9
curriculum:
  zeta: 0.9
