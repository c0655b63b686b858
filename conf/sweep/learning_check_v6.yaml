# @package _global_
# The learning check: the paper's method (ours) from scratch at the fixed pose on the three learning-check envs x
# 3 seeds, up to 2M steps each (budget=learning_check), tested at every 50k-step checkpoint by the
# deterministic and the sampling policy. About 3 h per run (~185 frames/s each, two at once on the 2-core VM;
# where measured: docs/history.md); each run resumes from its last checkpoint with the same command, so the
# sweep spans sittings.
#   python run.py -m +sweep=learning_check_v6 hydra/launcher=local_parallel
# Baselines by the same protocol:
#   python -m adadex.rl.baselines --policy zero|random +exp=ours env=<env> curriculum=fixed eval.sigma=0 \
#     budget=learning_check sweep_name=learning_check_v6 results_dir=results/diagnosis
defaults:
  - override /budget: learning_check

sweep_name: learning_check_v6
results_dir: results/diagnosis  # a probe, read by no table (results/README.md)
curriculum:
  mode: fixed  # a value, not the group: +exp=ours selects the curriculum group after this file
eval:
  sigma: 0.0
hydra:
  sweeper:
    params:
      +exp: ours
      env: mustard_pose1,cracker_pose2,sugar_pose1
      seed: 0,1,2
