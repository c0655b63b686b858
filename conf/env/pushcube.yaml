# Developer env: ManiSkill's built-in PushCube-v1 (no downloaded assets), the peer check of the PPO stack
# against a task ManiSkill's own PPO solves (docs/experiments.md, "Peer check"); not part of the paper's grids.
name: pushcube
task: pushcube
maniskill_id: PushCube-v1
horizon: 50
