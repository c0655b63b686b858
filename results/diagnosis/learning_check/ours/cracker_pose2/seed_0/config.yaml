env:
  name: cracker_pose2
  task: cracker_pose2
  maniskill_id: null
  horizon: 80
  control_freq: 20
  kwargs: {}
  reference: null
  nan_policy: terminate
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
  map_contact_groups: fingers
  map_obj_scale: 10.0
  map_obj_decay: 50.0
  map_obj_rot_weight: 0.1
  map_lift_bonus: 2.5
  map_lift_height: 0.05
  map_obj_needs_contact: false
curriculum:
  mode: fixed
  zeta: 0.8
  increment: 0.01
  window: 100
  fixed_fraction: 0.4
  min_episodes_between_updates: 100
  clear_window_on_update: true
  p_max: 0.05
  theta_max_deg: 30.0
algo:
  name: ppo
  lr: 0.0003
  gamma: 0.99
  lmbda: 0.95
  clip_epsilon: 0.2
  epochs: 8
  num_minibatches: 8
  entropy_coef: 0.0
  critic_coef: 0.5
  max_grad_norm: 0.5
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
  init_log_std: -0.5
  norm_obs: true
  samples_mc_entropy: 1
  anneal_lr: false
  collector: sync
sim:
  name: auto
  backend: auto
  num_envs: null
  parallel: false
  device: auto
budget:
  name: cpu
  total_steps: 240000
  rollout_steps: 256
  num_envs: null
  eval_episodes: 20
  checkpoint_every: 25000
  log_every: 1
eval:
  sigma: 0.0
  episodes: null
  deterministic: true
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
exp_name: ours
sweep_name: learning_check
seed: 0
results_dir: results
runs_dir: runs
run_dir: runs/learning_check/ours/cracker_pose2/seed_0/cpu-67e1ec4cc4bc
resume: auto
sparse_reward: false
allow_dirty: false
fail_at_step: null
