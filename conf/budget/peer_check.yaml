# @package _global_
# The peer check's budget (+exp=peer_ppo): ManiSkill's CPU PPO example trains PickCube-v1 for 1.5M steps in
# batches of 3,200 (16 envs x 200 steps); here one in-process sub-env collects the same batch.
budget:
  name: peer_check
  total_steps: 1_500_000
  rollout_steps: 3200
  eval_episodes: 50
  checkpoint_every: 100_000
  log_every: 1
eval:
  at_checkpoints: true
