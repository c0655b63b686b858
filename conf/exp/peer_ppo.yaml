# @package _global_
# Peer check of the PPO stack: this project's trainer on ManiSkill's PickCube-v1 (state
# observations, CPU), with the settings of ManiSkill's own CPU PPO example (examples/baselines/ppo/ppo_cpu.py:
# 16 envs x 200 steps = 3,200-sample batches, 8 epochs x 8 minibatches, gamma 0.8, lambda 0.9, target_kl 0.1,
# log-std -0.5, 1.5M steps), so "our PPO is wrong" and "the grasp task is hard" can be told apart.
# python run.py +exp=peer_ppo seed=<k>  (PickCube-v1, 1.5M steps: about 2-3 h here; not run yet)
# python run.py +exp=peer_ppo env=pushcube budget.total_steps=400000 seed=0  (PushCube-v1: ~55 min here; run,
#   results/diagnosis/peer_check and docs/experiments.md, "Peer check")
defaults:
  - override /env: pickcube
  - override /curriculum: fixed  # the fixed task pose; its own test (not the grasp protocol)
  - override /budget: peer_check

exp_name: peer_ppo
algo:  # the rest of that update (gamma, lambda, epochs, minibatches, target_kl) is PPOConf's default
  reward_scale: 1.0
  init_log_std: -0.5
# eval.sigma stays at its default: a built-in ManiSkill task draws its own initial poses (no pose-noise knob)
