# Entry config of run.py. Typed by adadex.config.RunConfig ("run_schema"): unknown keys and wrong
# types fail at compose time. Presets: +exp=<name> (conf/exp/), grids: -m +sweep=<name> (conf/sweep/).
defaults:
  - run_schema
  - env: sugar_pose2
  - reward: following
  - curriculum: curriculum
  - protocol: curriculum  # fixed | curriculum | direct: the curriculum mode with its test range (conf/protocol/)
  - start: demo  # demo | preapproach: where the robot starts (conf/start/)
  - algo: ppo
  - sim: auto
  - budget: cpu
  - logger: tensorboard
  - _self_

exp_name: ours
sweep_name: single
seed: 0
results_dir: ${adadex_results_dir:}  # results/ for a declared table sweep (conf/sweep/), else outputs/results
runs_dir: runs
resume: auto

# Run folders are keyed by the config (run_dir ends in <budget.name>-<config hash>, adadex.run_identity.run_key):
# runs of different configs never share a checkpoint; the same config resumes. The callback checks
# the composed config (overrides, values, writable folders, launcher) before any job starts.
hydra:
  callbacks:
    composed:
      _target_: adadex.preflight.ComposedCallback
  run:
    dir: ${run_dir}
  sweep:
    dir: ${runs_dir}/${sweep_name}
    subdir: ${exp_name}/${env.name}/seed_${seed}/${adadex_run_key:}
  job:
    chdir: false
  output_subdir: .hydra
