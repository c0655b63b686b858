# @package _global_
# Beyond the paper: one reference edit per episode, chosen by a policy from the object's initial pose
# (DemoGrasp's single-step MDP on this suite's references), trained with PPO directly at sigma = 1 and tested at
# sigma = 1 (the paper's protocol) and at 1.5x the pose range (edit_policy.wide_test_scale).
defaults:
  - override /algo: edit_policy
  - override /protocol: direct

exp_name: edit_policy
