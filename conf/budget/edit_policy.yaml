# @package _global_
# Beyond the paper: the edit policy's budget, 500k simulated steps per env and seed (1/400 of the
# paper's 200M; at most 2M for the edit policy, docs/edit_policy_plan.md). About 6,500 decisions; ~1.3 h
# per run on one core of the project's 2-core VM at ~105 simulated steps/s with another job beside it. Project choice.
budget:
  name: edit_policy
  total_steps: 500_000
  rollout_steps: 256  # unused by algo=edit_policy (edit_policy.decisions_per_batch sets its batch)
  eval_episodes: 20
  checkpoint_every: 25_000  # unused: the edit policy checkpoints after every iteration
  log_every: 1
