# @package _global_
# Beyond the paper: a shorter edit-policy budget, 200k simulated steps per run (~20 min on one core of
# the project's 2-core VM beside another job), for the skill library's three bleach skills (Table IV). Project choice.
budget:
  name: edit_policy_200k
  total_steps: 200_000
  rollout_steps: 256  # unused by algo=edit_policy
  eval_episodes: 20
  checkpoint_every: 25_000  # unused: the edit policy checkpoints after every iteration
  log_every: 1
