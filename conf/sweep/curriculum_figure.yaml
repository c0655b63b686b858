# @package _global_
# Curriculum figure: sugar box, two poses, zeta grid (adadex.curriculum.ZETA_GRID) + direct training, 5 seeds.
sweep_name: curriculum_figure
hydra:
  sweeper:
    params:
      +exp: zeta_0.5,zeta_0.6,zeta_0.7,zeta_0.8,zeta_0.9,direct
      env: sugar_pose1,sugar_pose2
      seed: range(5)
