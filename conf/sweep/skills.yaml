# @package _global_
# Skill library (section 8): ours on the three bleach skills x 5 seeds.
sweep_name: skills
hydra:
  sweeper:
    params:
      +exp: ours
      env: bleach_bottom,bleach_upper_middle,bleach_lying
      seed: range(5)
