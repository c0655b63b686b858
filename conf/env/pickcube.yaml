# Developer env: ManiSkill's built-in PickCube-v1 (no downloaded assets). Used by adapter tests and
# as a fallback sanity check of the PPO stack; not part of the paper's grids.
name: pickcube
task: pickcube
maniskill_id: PickCube-v1
horizon: 50
