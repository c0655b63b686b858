env:
  name: cracker_pose1
  task: cracker_pose1
  maniskill_id: null
  horizon: 96
  control_freq: 20
  kwargs:
    start_check: count
  reference: v4
  nan_policy: terminate
  stop_at_success: false
  observe_reward_state: true
reward:
  kind: following
  use_traj: true
  use_contact: true
  use_height: true
  a1: 1.0
  a2: 0.03
  eta: 30.0
  b: 0.2
  eps: 0.04
  traj_frames: all
  contact_reward: 2.0
  contact_min_other: 2
  height_scale: 50.0
  target_height: 0.2
  success_bonus: 20.0
  map_hand_scale: 10.0
  map_hand_decay: 10.0
  map_hand_rot_weight: 0.1
  map_contact_per_group: 0.5
  map_contact_groups: gate
  map_obj_scale: 10.0
  map_obj_decay: 50.0
  map_obj_rot_weight: 0.1
  map_lift_bonus: 2.5
  map_lift_height: 0.05
  map_obj_needs_contact: false
curriculum:
  mode: direct
  zeta: 0.8
  increment: 0.01
  window: 100
  fixed_fraction: 0.4
  min_episodes_between_updates: 100
  clear_window_on_update: true
  p_max: 0.05
  theta_max_deg: 30.0
algo:
  name: edit_policy
  lr: 0.0003
  gamma: 0.8
  lmbda: 0.9
  clip_epsilon: 0.2
  epochs: 8
  num_minibatches: 8
  entropy_coef: 0.0
  critic_coef: 0.5
  max_grad_norm: 0.5
  grad_clip: separate
  normalize_advantage: true
  clip_value: false
  actor_hidden:
  - 256
  - 256
  - 256
  critic_hidden:
  - 256
  - 256
  - 256
  init_log_std: -1.2
  norm_obs: true
  samples_mc_entropy: 1
  anneal_lr: false
  action_dist: normal
  target_kl: 0.1
  reward_scale: 0.01
  warmstart_episodes: 0
  warmstart_noise: 0.2
  warmstart_sigma: 0.0
  warmstart_epochs: 50
  warmstart_lr: 0.001
  warmstart_bc_coef: 0.0
  warmstart_bc_decay: 1.0
  collector: sync
sim:
  name: auto
  backend: auto
  num_envs: null
  parallel: false
  device: auto
budget:
  name: edit_policy_200k
  total_steps: 200000
  rollout_steps: 256
  num_envs: null
  eval_episodes: 20
  checkpoint_every: 25000
  log_every: 1
eval:
  sigma: 1.0
  episodes: 100
  deterministic: true
  at_checkpoints: false
  checkpoint_episodes: null
  stochastic_at_checkpoints: true
  hold_s: 2.0
  pose_split: final
logger:
  name: tensorboard
  tensorboard: true
  progress_bar: false
search:
  population: 24
  elites: 6
  smoothing: 0.5
  episodes_per_candidate: 2
  lower:
  - -0.02
  - -0.05
  - -0.08
  - 0.0
  - 0.0
  upper:
  - 0.08
  - 0.05
  - 0.04
  - 1.2
  - 0.1
  init_mean:
  - 0.0
  - 0.0
  - 0.0
  - 0.6
  - 0.03
  uniform_generations: 2
  init_std_fraction: 0.35
  min_std_fraction: 0.1
  lift_credit: 0.5
  lift_floor: 0.02
  object_centric: true
  test_episodes: 10
  ramp: 8
  select: last
  replay_lead: null
edit_policy:
  decisions_per_batch: 32
  epochs: 8
  minibatch_size: 16
  lr: 0.0003
  clip_epsilon: 0.2
  hidden:
  - 64
  - 64
  init_log_std: -0.7
  init_mean:
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  half_range:
  - 0.03
  - 0.03
  - 0.03
  - 0.4
  - 0.05
  grasp_yaw_range: 0.5236
  lift_credit: 0.5
  lift_floor: 0.02
  collision_coef: 0.5
  collision_depth: 0.01
  test_every: 5
  test_episodes: 10
  wide_test_scale: 1.5
  ramp: 8
  replay_lead: null
  pose_estimate_noise:
  - 5.0
  - 3.0
exp_name: edit_policy_yaw
sweep_name: real_conditions
seed: 1
results_dir: /work/runs/rc_c1/results
runs_dir: /work/runs/rc_v2
run_dir: /work/runs/rc_v2/real_conditions/edit_policy_yaw/cracker_pose1/seed_1/edit_policy_200k-8118f7359e04
resume: auto
sparse_reward: false
allow_dirty: false
overwrite: false
fail_at_step: null
