# @package _global_
# Seconds per run (tests): one in-process env, short episodes, tiny nets; checkpoints exercised.
budget:
  name: smoke
  total_steps: 192
  rollout_steps: 32
  eval_episodes: 2
  checkpoint_every: 64
  log_every: 1
# the sub-env count goes to sim.num_envs (not budget.num_envs), so an explicit sim.num_envs=N wins
sim:
  num_envs: 1
env:
  horizon: 16
algo:
  epochs: 2
  num_minibatches: 2
  actor_hidden: [32, 32]
  critic_hidden: [32, 32]
