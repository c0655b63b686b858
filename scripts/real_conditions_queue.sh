#!/bin/bash
# The real_conditions sweep as two queues of cells, for a 2-core machine across sittings: each cell is one
# training run plus its zero / random baselines, from a clean worktree (the results need provenance).
#   bash scripts/real_conditions_queue.sh QUEUE WORKTREE [RUNS_DIR]    # QUEUE = 0 or 1, one per core
# A cell with a result is skipped; a cut one resumes from its checkpoint in RUNS_DIR (same command). Order: seed-major
# over the 8 envs; queue 0 takes the even cells, queue 1 the odd ones. sugar_pose2 is skipped: its shipped grasp waits
# for one scored over the pose range (docs/beyond_paper.md, 3c). Then copy WORKTREE/results/real_conditions into the
# main tree, `python scripts/portable_paths.py --runs-dir RUNS_DIR results/real_conditions`, `make tables`, commit.
# DRY=1 only lists the cells the queue would run, in order.
set -u
Q=${1:?queue 0 or 1}
WT=${2:?a clean worktree of this repository}
RUNS=${3:-/work/runs}
PY=${PYTHON:-$(cd "$(dirname "$0")/.." && pwd)/.venv/bin/python}
cd "$WT" || exit 2
if [ -n "$(git status --porcelain --untracked-files=no)" ]; then
  echo "real_conditions_queue: $WT has uncommitted changes (results need provenance)" >&2
  exit 2
fi
i=0
for seed in 0 1 2 3 4; do
  for env in mustard_pose1 mustard_pose2 bleach_pose1 bleach_pose2 cracker_pose1 cracker_pose2 sugar_pose1 sugar_pose2; do
    cell=$i
    i=$((i + 1))
    [ "$env" = sugar_pose2 ] && continue
    [ $((cell % 2)) -eq "$Q" ] || continue
    [ -f "results/real_conditions/edit_policy_yaw/$env/seed_$seed/metrics.json" ] && continue
    if [ -n "${DRY:-}" ]; then echo "$env seed $seed"; continue; fi
    echo "[queue $Q] $(date +%T) start $env seed $seed"
    "$PY" run.py +sweep=real_conditions +exp=edit_policy_yaw env="$env" seed="$seed" runs_dir="$RUNS" \
      logger.progress_bar=false || { echo "[queue $Q] stopped at $env seed $seed"; exit 1; }
    for pol in zero random; do
      "$PY" -m adadex.rl.baselines --policy "$pol" +sweep=real_conditions +exp=edit_policy_yaw env="$env" seed="$seed" || exit 1
    done
  done
done
[ -n "${DRY:-}" ] || echo "[queue $Q] $(date +%T) done"
