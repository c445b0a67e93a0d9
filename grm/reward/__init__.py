"""The GRM as an RL reward: consistency-checked progress online, shaped reward, gymnasium wrappers."""

from grm.reward.online import GRMReward, GRMRewardVectorWrapper, GRMRewardWrapper, RewardConfig, RewardStep

__all__ = ["GRMReward", "GRMRewardVectorWrapper", "GRMRewardWrapper", "RewardConfig", "RewardStep"]
