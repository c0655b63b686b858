# AdaDexGrasp: R = R_t + R_c (1 + R_h) (trajectory following). Defaults: adadex.rewards.RewardConfig.
kind: following
