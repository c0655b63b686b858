# @package _global_
# Beyond the paper, REJECTED (kept to reproduce it): residual_edit_oc with the paper's dense reward.
# PPO (ours' reward) on residual actions around the object-centric, searched reference:
# target = reference(t) + action, so the initial policy (mean 0) replays the demo_edit_oc result and PPO
# corrects it in closed loop. Trained and tested at sigma = 1. Needs the demo_edit_oc run of the same
# env and seed (its steps are recorded as pretrain_steps and count toward this variant's budget).
defaults:
  - override /protocol: direct

exp_name: residual_edit_oc_dense
env:
  # the edit search's artifact: its reference with the searched edit applied (content-hashed; its search
  # steps in the provenance)
  reference: ${adadex_artifacts_dir:beyond}/beyond/demo_edit_oc/${env.name}/seed_${seed}/edited_reference.npz
  kwargs:
    action_mode: residual
    object_centric: true
algo:
  init_log_std: -1.5  # project choice: exploration noise small next to the residual's range
