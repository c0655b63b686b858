# @package _global_
# Beyond the paper: demo_edit with the object-centric reference (the hand trajectory moves with the
# object's initial pose), searched directly at sigma = 1 and tested at sigma = 1 (the paper's protocol).
defaults:
  - override /algo: edit_search
  - override /curriculum: direct

exp_name: demo_edit_oc
search:
  object_centric: true
eval:
  sigma: 1.0
