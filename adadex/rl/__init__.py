"""adadex.rl: TorchRL adapter for ManiSkill, PPO trainer, evaluation, checkpoints, results.

Modules: torchrl_env (EnvBase adapter + factories), policy, normalizer, ppo (PPOTrainer),
evaluate (test protocol), checkpoint, results (results contract), logging (TensorBoard tags).
Heavy imports stay in the submodules.
"""
