# GPU sim: one ManiSkill env with many sub-envs on physx_cuda; learner on the same GPU.
name: gpu
backend: physx_cuda
num_envs: 4096
device: cuda
