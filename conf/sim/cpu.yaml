# CPU sim. Default: one in-process ManiSkill CPU env (measured fastest on the shared 2-core box, see
# docs/experiments.md). sim.num_envs=N: N single-env sims, in-process SerialEnv (parallel=false) or
# TorchRL ParallelEnv worker processes with 1 torch thread each (parallel=true).
name: cpu
backend: cpu
num_envs: 1
parallel: false
device: cpu
