# @package _global_
# Direct training (curriculum figure): ours' reward, sigma = 1 from the start.
defaults:
  - override /protocol: direct

exp_name: direct
