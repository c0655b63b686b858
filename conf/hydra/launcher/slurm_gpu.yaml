# SLURM example (hydra-submitit-launcher): one GPU job per run.
#   python run.py -m +sweep=main_table budget=paper hydra/launcher=slurm_gpu hydra.launcher.partition=<yours>
# Plain `hydra/launcher=submitit_slurm` works too (plugin defaults); this file only sets sensible sizes.
defaults:
  - submitit_slurm

timeout_min: 1440
nodes: 1
tasks_per_node: 1
gpus_per_node: 1
cpus_per_task: 8
mem_gb: 64
array_parallelism: 64
partition: null
setup: []
