# @package _global_
# Paper budget: 200M env steps (80M fixed pose = curriculum.fixed_fraction 0.4, then 120M curriculum).
# GPU (sim=auto picks physx_cuda): 4096 sub-envs x 50 steps = 204,800 frames per PPO iteration.
budget:
  name: paper
  total_steps: 200_000_000
  rollout_steps: 50
  eval_episodes: 100
  checkpoint_every: 5_000_000
  log_every: 1
curriculum:
  fixed_fraction: 0.4
