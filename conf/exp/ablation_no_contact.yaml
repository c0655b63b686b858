# @package _global_
# Table II: no contact term (height paid without the contact gate), fixed initial pose.
defaults:
  - override /protocol: fixed

exp_name: ablation_no_contact
reward:
  use_contact: false
