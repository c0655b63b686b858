# @package _global_
# The paper's protocol for Tables I and the curriculum figure: train at the fixed pose, then widen the initial
# pose (sigma) by the success-gated curriculum; test over the whole range (eval.sigma = 1, its default).
defaults:
  - override /curriculum: curriculum
