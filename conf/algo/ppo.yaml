# PPO (TorchRL ClipPPOLoss + GAE). Defaults in adadex.config.PPOConf.
name: ppo
