# @package _global_
# Direct training: the whole initial-pose range (sigma = 1) from the first episode, tested over the same range.
defaults:
  - override /curriculum: direct
