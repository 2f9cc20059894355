#!/usr/bin/env bash
# The evidence grid (lwail/suites/evidence.toml) at quick scale, seed 0, through the suite runner.
# Usage: bash bench/evidence.sh TASKS ROWS     e.g. halfcheetah,walker2d lwail,td3
#   ROWS are row slugs (`lwail suite run evidence --dry-run` lists them); JOBS=2 runs at once
#   (default 2, one core and one torch thread each); SEEDS=1-2 runs other seeds (default 0).
#   A rerun keeps complete runs.
# Each task's data is made once in the data home (.cache/, not committed): 1M random transitions
# and 10 stochastic episodes of the RL Zoo expert in ../shared (the release's rule then imitates
# the best of them). Runs land in results/quick/evidence/quick/ROW/TASK/seed0/, the console
# logs (progress-bar frames dropped) in results/quick/evidence/logs/. OUT=DIR writes elsewhere
# (DIR/evidence/...). Off-policy and GAIL-type runs checkpoint: the same command resumes them.
set -euo pipefail
cd "$(dirname "$0")/.."
LWAIL=${LWAIL:-.venv/bin/lwail}
EXPERTS=${EXPERTS:-../shared/data/experts}
OUT=${OUT:-results/quick}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
logs=$OUT/evidence/logs
mkdir -p "$logs"
tasks=$1 rows=$2

expert_zip() {
  case $1 in
    hopper) echo "$EXPERTS/tqc-Hopper-v3.zip" ;;
    halfcheetah) echo "$EXPERTS/tqc-HalfCheetah-v3.zip" ;;
    walker2d) echo "$EXPERTS/tqc-Walker2d-v3.zip" ;;
    # RL Zoo's Ant expert acts on normalized observations: its statistics are named explicitly
    ant | ant-no-contacts) echo "$EXPERTS/trpo-Ant-v3.zip --vecnormalize $EXPERTS/trpo-Ant-v3-vecnormalize.pkl" ;;
    *) echo "bench/evidence.sh: no expert policy for task $1" >&2; exit 2 ;;
  esac
}

# tqdm redraws its bar with carriage returns; the committed logs keep the lines between frames.
log_to() { tr '\r' '\n' | grep --line-buffered -v -E '[0-9]+%\|' | tee "$1"; }

home=${MINARI_DATASETS_PATH:-.cache/minari}
for task in ${tasks//,/ }; do
  if [ ! -e "$home/lwail/$task/random-v0" ]; then
    $LWAIL data random "$task" --size 1000000 2>&1 | log_to "$logs/data-random-$task.log"
  fi
  if [ ! -e "$home/lwail/$task/expert-v0" ]; then
    $LWAIL data expert "$task" --policy $(expert_zip "$task") --episodes 10 --stochastic 2>&1 |
      log_to "$logs/data-expert-$task.log"
  fi
done
$LWAIL suite run evidence --rows "$rows" --tasks "$tasks" --seeds "${SEEDS:-0}" --out "$OUT" \
  --num-cpus "${JOBS:-2}" --max-concurrent "${JOBS:-2}" 2>&1 | log_to "$logs/run-$tasks-$rows${SEEDS:+-seeds$SEEDS}.log"
