# @package _global_
# `make run`'s edit-policy budget: 24k simulated steps (about 10 PPO iterations of 32 decisions), a few minutes on
# the 2-core VM; the grasp-yaw edit policy reached 90-100 % test success at sigma = 1 on mustard_pose1 within
# 12-23k steps (results/beyond/edit_policy_yaw). Project choice.
budget:
  name: edit_policy_demo
  total_steps: 24_000
  rollout_steps: 256  # unused by algo=edit_policy
  eval_episodes: 20
  checkpoint_every: 25_000  # unused: the edit policy checkpoints after every iteration
  log_every: 1
