# physx_cuda with one batched env when CUDA is available, else CPU worker processes.
name: auto
backend: auto
num_envs: null
parallel: false
device: auto
