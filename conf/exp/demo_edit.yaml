# @package _global_
# Beyond the paper: pick one edit of the retargeted reference (hand base offset + finger squeeze) by
# CEM on the binary success of open-loop replays, at the fixed initial pose; tested at sigma = 0.
defaults:
  - override /algo: edit_search
  - override /protocol: fixed

exp_name: demo_edit
search:
  object_centric: false
