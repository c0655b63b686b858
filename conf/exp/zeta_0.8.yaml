# @package _global_
# Curriculum figure: ours at zeta = 0.8, the default (adadex.curriculum.CurriculumConfig; grid ZETA_GRID), under
# the figure's name so its runs sit beside the other zetas.
exp_name: zeta_0.8
