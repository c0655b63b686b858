# @package _global_
# Table II: no height term (success bonus kept), fixed initial pose.
defaults:
  - override /protocol: fixed

exp_name: ablation_no_height
reward:
  use_height: false
