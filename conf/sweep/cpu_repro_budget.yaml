# @package _global_
# The CPU budget probe: the paper's method (ours) at the fixed pose on the three learning-check envs for
# 1M steps, tested (fixed pose, 2 episodes of the one case) at every 25k-step checkpoint. budget=cpu_repro is
# the smallest of 250k / 500k / 1M at which >= 2 of the 3 envs reach >= 50 % test success (results/cpu_repro_budget).
#   python run.py -m +sweep=cpu_repro_budget hydra/launcher=local_parallel
defaults:
  - override /budget: cpu_1m

sweep_name: cpu_repro_budget
curriculum:
  mode: fixed  # a value, not the group: +exp=ours selects the curriculum group after this file
eval:
  sigma: 0.0
  at_checkpoints: true
  checkpoint_episodes: 2
hydra:
  sweeper:
    params:
      +exp: ours
      env: mustard_pose1,cracker_pose2,sugar_pose1
      seed: "0"
