"""`make matrix`: fill the paper's tables. Every table is a matrix of training runs, declared by its sweep
(conf/sweep/<table>.yaml: `sweep_name` and a `hydra.sweeper.params` grid of `+exp`, `env`, `seed`); this module
lists, at one budget, the cells (exp, env, seed) whose result is **missing** or **stale**, and runs them.

    python -m adadex.matrix --plan [--budget cpu] [--tables main_table,ablation_table,curriculum_figure]
    python -m adadex.matrix --hours 2 --jobs 2 [--envs ...] [--exps ...] [--seeds ...]

A cell is **present** when `make tables` would use its result (adadex.analysis.aggregate.load_results: the
folder results/<sweep_name>/<exp>/<env>/seed_<k>/ holds a run of status "ok", not broken, not a duplicate seed)
and that result is current. **Missing**: no such result (none, a failed run, a broken file). **Stale**: a result
the tables would use, made under something else than what the cell runs now:
  - another budget, or another config: its `config_hash` differs from the hash of the cell's config composed now
    (`python run.py +exp=<exp> env=<env> seed=<k> +sweep=<table> budget=<budget>`; adadex.run_identity.config_hash), the
    keys that differ named from the config.yaml beside it;
  - another robot reference: its reference content hash (a result without one: the version-1 reference of its
    task, as the tables read it) or retarget version differs from the file the cell's env loads now;
  - another training code: its `training_version` (adadex.run_identity.TRAINING_VERSION; absent: 0) differs.
The git commit is not compared: most commits do not change what a run learns (TRAINING_VERSION says when one does).

Running (without --plan): refused on a dirty tree when the results can be committed (the runs need provenance,
adadex.provenance.dirty_tree_refusal); then the cells run in the plan's order, `--jobs` at a time, each as
`python run.py <the cell's overrides>` (its output in <runs_dir>/matrix_logs/), while their estimated time fits in
`--hours` of wall clock; at the end of the time every running cell gets SIGINT (run.py exits 130 and the same
command resumes it from its last checkpoint, adadex.interrupt), so the next `make matrix` goes on from there. A
stale result is replaced (`overwrite=true`; committed results stay in git history, an uncommitted one is never
replaced: commit it first); a failed cell is reported and not started again in the same sitting.

Estimates come from the frames/s that finished runs recorded on this machine (adadex.train's PACE_FILE in the runs
folder, the same source as run.py's `[run] budget ...` line), steps from adadex.run_config.step_plan minus what a
checkpoint of the cell's config already holds; "unknown" where nothing was measured yet.
"""

from adadex.matrix.cli import main
from adadex.matrix.plan import Cell, MatrixError, Plan, build_plan, format_plan, stale_reasons
from adadex.matrix.run import run_plan

__all__ = ["Cell", "MatrixError", "Plan", "build_plan", "format_plan", "main", "run_plan", "stale_reasons"]
