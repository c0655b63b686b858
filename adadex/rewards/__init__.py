"""adadex.rewards: AdaDexGrasp dense rewards (trajectory following, contact, height) and the ViViDex
trajectory-mapping baseline. See docs/rewards.md."""

from adadex.rewards.compose import TERM_KEYS, GraspReward, build_reward
from adadex.rewards.config import RewardConfig

__all__ = ["RewardConfig", "GraspReward", "build_reward", "TERM_KEYS"]
