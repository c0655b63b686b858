# @package _global_
# Beyond the paper: PPO on residual actions around the object-centric, searched reference:
# target = reference(t) + action, so the initial policy (mean 0) replays the demo_edit_oc result and PPO
# corrects it in closed loop. Reward: the env's binary success (sparse_reward), as the search's; the
# paper's dense reward pays its height term only with thumb + 2 fingers in contact, which the searched
# grasps do not all have, so PPO on it trades the grasp for trajectory progress (measured, docs/beyond_paper.md).
# Trained and tested at sigma = 1. Needs the demo_edit_oc run of the same env and seed (its edited_reference.npz; its steps are
# recorded as pretrain_steps and count toward this variant's budget).
defaults:
  - override /protocol: direct

exp_name: residual_edit_oc
env:
  # the edit search's artifact: its reference with the searched edit applied (content-hashed; its search
  # steps in the provenance)
  reference: ${adadex_artifacts_dir:beyond}/beyond/demo_edit_oc/${env.name}/seed_${seed}/edited_reference.npz
  kwargs:
    action_mode: residual
    object_centric: true
algo:
  init_log_std: -1.5  # project choice: exploration noise small next to the residual's range
sparse_reward: true
