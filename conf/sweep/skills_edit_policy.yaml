# @package _global_
# Skill library with the edit policy (beyond the paper; Table IV's "best variant" when ours does not reach
# 50 % at the CPU budget): the three bleach skills, seed 0, budget edit_policy_200k. Execute the selections with
#   python -m adadex.skills protocol --backend offline --executor edit_policy --manifest adadex/skills/skills_edit_policy.yaml
#   python run.py -m +sweep=skills_edit_policy
defaults:
  - override /budget: edit_policy_200k

sweep_name: skills
hydra:
  sweeper:
    params:
      +exp: edit_policy
      env: bleach_bottom,bleach_upper_middle,bleach_lying
      seed: "0"
