# @package _global_
# Curriculum figure: ours with zeta = 0.5 (grid adadex.curriculum.ZETA_GRID).

exp_name: zeta_0.5
curriculum:
  zeta: 0.5
