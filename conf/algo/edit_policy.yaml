# Beyond the paper: a pose-conditioned edit policy, PPO on a one-step MDP (adadex.algos.edit_policy).
# Settings: the `edit_policy` node (adadex.config.EditPolicyConf); the `algo` node's PPO settings are unused.
name: edit_policy
