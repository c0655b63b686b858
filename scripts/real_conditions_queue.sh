#!/bin/bash
# The real_conditions sweep as two queues of cells, for a 2-core machine across sittings: each cell is one
# training run plus its zero / random baselines, from a clean worktree (the results need provenance).
#   bash scripts/real_conditions_queue.sh QUEUE WORKTREE [RUNS_DIR]    # QUEUE = 0 or 1 (one per core) or all
# A cell with a result is skipped; a cut one resumes from its checkpoint in RUNS_DIR (same command). Order: seed-major
# over the 8 envs; queue 0 takes the even cells, queue 1 the odd ones (QUEUE = all: every cell). ENVS="a b" runs only
# those envs. sugar_pose2 runs only from a worktree that has its grasp scored over the pose range (commit
# SUGAR_POSE2_GRASP and later; docs/beyond_paper.md, 3c). Then copy WORKTREE/results/real_conditions into the main
# tree, `python scripts/portable_paths.py --runs-dir RUNS_DIR results/real_conditions`, `make tables`, commit.
# DRY=1 only lists the cells the queue would run, in order.
set -u
Q=${1:?queue 0, 1 or all}
WT=${2:?a clean worktree of this repository}
RUNS=${3:-/work/runs}
case "$Q" in 0|1|all) ;; *) echo "real_conditions_queue: QUEUE must be 0, 1 or all, got '$Q'" >&2; exit 2 ;; esac
PY=${PYTHON:-$(cd "$(dirname "$0")/.." && pwd)/.venv/bin/python}
cd "$WT" || exit 2
if [ -n "$(git status --porcelain --untracked-files=no)" ]; then
  echo "real_conditions_queue: $WT has uncommitted changes (results need provenance)" >&2
  exit 2
fi
SUGAR_POSE2_GRASP=7b1b85e  # sugar_pose2's grasp scored on moved replays over the whole range, and its v4 rebuilt on it
if ! git merge-base --is-ancestor "$SUGAR_POSE2_GRASP" HEAD 2>/dev/null; then
  echo "real_conditions_queue: $WT predates $SUGAR_POSE2_GRASP (sugar_pose2's grasp over the range): sugar_pose2 skipped" >&2
  OLD_SUGAR=1
fi
ALL_ENVS="mustard_pose1 mustard_pose2 bleach_pose1 bleach_pose2 cracker_pose1 cracker_pose2 sugar_pose1 sugar_pose2"
i=0
for seed in 0 1 2 3 4; do
  for env in $ALL_ENVS; do
    cell=$i
    i=$((i + 1))
    case " ${ENVS:-$ALL_ENVS} " in *" $env "*) ;; *) continue ;; esac
    [ "$env" = sugar_pose2 ] && [ -n "${OLD_SUGAR:-}" ] && continue
    [ "$Q" = all ] || [ $((cell % 2)) -eq "$Q" ] || continue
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
