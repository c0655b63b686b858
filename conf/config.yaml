# Entry config of run.py. Typed by adadex.config.RunConfig ("run_schema"): unknown keys and wrong
# types fail at compose time. Presets: +exp=<name> (conf/exp/), grids: -m +sweep=<name> (conf/sweep/).
defaults:
  - run_schema
  - env: sugar_pose2
  - reward: following
  - curriculum: curriculum
  - algo: ppo
  - sim: auto
  - budget: cpu
  - logger: tensorboard
  - _self_

exp_name: ours
sweep_name: single
seed: 0
results_dir: results
runs_dir: runs
resume: auto

hydra:
  callbacks:
    composed:
      _target_: adadex.config.ComposedCallback
  run:
    dir: ${run_dir}
  sweep:
    dir: ${runs_dir}/${sweep_name}
    subdir: ${exp_name}/${env.name}/seed_${seed}
  job:
    chdir: false
  output_subdir: .hydra
