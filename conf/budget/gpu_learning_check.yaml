# @package _global_
# The GPU learning check: the learning check of `ours` (fixed pose) on the GPU sim, in the few minutes a lent device
# gives (`make bench-gpu`, benchmarks/bench_gpu.py part "learning_check"). With sim.num_envs=1024 a batch is one
# 80-step episode of every sub-env (81,920 samples); the update is the CPU regime of adadex.config.PPOConf scaled
# to the batch: the same gamma 0.8 / lambda 0.9 / target_kl, 8 epochs x 8 minibatches (of 10,240 here). The bench
# sets total_steps from the PPO pace it measured just before, to fit its time; 40 batches here [ours].
budget:
  name: gpu_learning_check
  total_steps: 3_276_800
  rollout_steps: 80
  eval_episodes: 64
  checkpoint_every: 819_200
  log_every: 1
eval:
  at_checkpoints: true
