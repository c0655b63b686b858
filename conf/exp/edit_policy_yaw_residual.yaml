# @package _global_
# Beyond the paper (closed loop): edit_policy_residual on top of the grasp-yaw edit policy
# (+exp=edit_policy_yaw of the same env and seed): PPO on small residual actions around the edited reference,
# success reward; the edit policy's training steps count toward this variant's budget (pretrain_steps).
defaults:
  - edit_policy_residual

exp_name: edit_policy_yaw_residual
env:
  kwargs:
    edit_rule: ${adadex_artifacts_dir:beyond}/beyond/edit_policy_yaw/${env.name}/seed_${seed}/edit_rule.npz
