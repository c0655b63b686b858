# @package _global_
# Beyond the paper: demo_edit with the object-centric reference (the hand trajectory moves with the
# object's initial pose; search.object_centric defaults to true), searched directly at sigma = 1 and tested at
# sigma = 1 (the paper's protocol).
defaults:
  - override /algo: edit_search
  - override /protocol: direct

exp_name: demo_edit_oc
