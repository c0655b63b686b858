# @package _global_
# Beyond the paper (closed loop): PPO on residual actions around the edit policy's reference. At each
# reset the env applies the trained edit policy's edit for the object's pose and moves the reference with the
# object (env.kwargs.edit_rule: the edit policy's edit_rule.npz); a zero action replays it exactly as the edit
# policy's episodes did (residual_lead = the PD-lag lead), so PPO only corrects it in closed loop. The success
# reward and the gentle update of residual_edit_oc_lowlr. Needs the edit_policy run of the same env and seed; its
# training steps are recorded as pretrain_steps and count toward this variant's budget. Tested at sigma = 1.
defaults:
  - override /protocol: direct

exp_name: edit_policy_residual
env:
  kwargs:
    action_mode: residual
    object_centric: true
    residual_lead: auto  # the replay's PD-lag lead (adadex.envs.agent.pd_lead_steps)
    edit_rule: ${adadex_artifacts_dir:beyond}/beyond/edit_policy/${env.name}/seed_${seed}/edit_rule.npz
algo:
  init_log_std: -1.5
  lr: 5.0e-5
  epochs: 4
sparse_reward: true
