# @package _global_
# Beyond the paper: residual_edit_oc with a gentler PPO update (project choice after residual_edit_oc's
# success rose 0.55 -> 0.67 in 18k steps and then collapsed to ~0.2 at lr 3e-4, 8 epochs).
defaults:
  - residual_edit_oc

exp_name: residual_edit_oc_lowlr
algo:
  lr: 5.0e-5
  epochs: 4
