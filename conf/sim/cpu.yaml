# CPU sim: num_envs single-env ManiSkill sims. parallel=false (default): in-process SerialEnv (measured faster
# on the shared 2-core box, see docs/experiments.md); parallel=true: TorchRL ParallelEnv workers, 1 torch thread each.
name: cpu
backend: cpu
num_envs: 2
parallel: false
device: cpu
