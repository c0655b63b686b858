# AdaDex: every target bootstraps what it needs (idempotent; fast the second time).
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.adadex-installed
BENCH ?=
ARGS ?=
PYTEST_WORKERS ?= 2

.PHONY: setup test lint run tables matrix bench bench-gpu demos references refine videos help

help:
	@echo "make setup | test | lint | run | tables | matrix [PLAN=1] | bench [BENCH=name] | bench-gpu | demos | references | refine"

$(STAMP): pyproject.toml scripts/install_python_deps.sh
	@bash scripts/install_python_deps.sh "$(VENV)"
	@touch $(STAMP)

setup: $(STAMP)
	@bash scripts/setup_system.sh

lint: $(STAMP)
	$(VENV)/bin/ruff check adadex tests run.py benchmarks scripts

test: setup lint
	$(PY) -m pytest -q -n $(PYTEST_WORKERS) --dist worksteal --durations=15 -m "not gpu" $(ARGS)

# `make run`: what grasps at random poses, in a few minutes: the grasp-yaw edit policy (beyond the paper:
# one edit of the reference per episode, chosen from the object's pose; docs/beyond_paper.md) trained on
# mustard_pose1 (budget edit_policy_demo, 24k simulated steps) and tested at sigma = 1 on 20 fresh poses, held to the
# end of the episode, beside the zero-edit baseline (the reference moved with the object, unedited) and the
# paper's Table I number for its method on that env. resume=false: a second `make run` starts fresh. It writes
# only git-ignored output (outputs/make_run/), so it never dirties the tree.
RUN_EXP := +exp=edit_policy_yaw env=mustard_pose1 budget=edit_policy_demo runs_dir=outputs/make_run/runs
run: setup
	$(PY) run.py $(RUN_EXP) results_dir=outputs/make_run/results overwrite=true resume=false $(ARGS)
	$(PY) -m adadex.rl.baselines --policy zero $(RUN_EXP) results_dir=outputs/make_run/results $(ARGS)
	$(PY) -m adadex.analysis.tables --results outputs/make_run/results --out outputs/make_run/tables --quick --all-runs
	@$(PY) -m adadex.analysis.headline --results outputs/make_run/results --exp edit_policy_yaw --env mustard_pose1 --paper-exp ours

tables: $(STAMP)
	$(PY) -m adadex.analysis.tables --results results --out paper_tables/generated

# `make matrix`: the cells (exp, env, seed) of the tables' sweeps whose result in results/ is missing or stale at
# BUDGET, run JOBS at a time (python run.py ... per cell) for HOURS of wall clock; at the end of the time the running
# cells get Ctrl-C and the next `make matrix` resumes them from their checkpoints (adadex.matrix). PLAN=1: print the
# plan (every missing / stale cell, why, and the time from this machine's measured pace) and run nothing.
# ENVS / EXPS / SEEDS narrow it (comma- or space-separated). HOURS=2 and JOBS=2 are the project's defaults.
BUDGET ?= cpu
HOURS ?= 2
TABLES ?= main_table,ablation_table,curriculum_figure
JOBS ?= 2
ENVS ?=
EXPS ?=
SEEDS ?=
PLAN ?=
matrix: $(STAMP)
	@$(PY) -m adadex.matrix --budget "$(BUDGET)" --hours "$(HOURS)" --tables "$(TABLES)" --jobs "$(JOBS)" \
		--envs "$(ENVS)" --exps "$(EXPS)" --seeds "$(SEEDS)" $(if $(filter 1 yes true,$(PLAN)),--plan)

bench: setup
	@$(PY) benchmarks/run_all.py $(BENCH)

bench-gpu:  # no setup: on a bare CUDA machine it uses python3 + the .gpu bundle (scripts/gpu_bundle.sh)
	@bash scripts/gpu_check.sh

demos: $(STAMP)
	$(PY) -m adadex.demos generate

references: $(STAMP)
	$(PY) -m adadex.retarget build-all

# Version 3: refine each reference in simulation (CEM grasp edit + recorded targets; about 1-15 min per task
# on one core). Grasps go to adadex/data/references_refined/, every search's report to results/refine/.
# TASKS="sugar_pose2 bleach_lying" limits it; REFINE_ARGS="--generations 30 --seed 1" passes settings.
refine: $(STAMP)
	$(PY) -m adadex.algos.refine $(TASKS) $(REFINE_ARGS)

# The robot replaying each reference open-loop (ManiSkill's recorder; needs a render device).
videos: setup
	@for t in $$($(PY) -c "from adadex.envs import TASKS; print(' '.join(TASKS))"); do \
		$(PY) -m adadex.envs replay $$t --video docs/videos | tail -n 1; done
