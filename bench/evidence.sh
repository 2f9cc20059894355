#!/usr/bin/env bash
# Issue 24's evidence grid (suites/evidence.toml) at quick scale, seed 0, one run at a time.
# Usage: bash bench/evidence.sh ROW:TASK [ROW:TASK ...]    e.g. lwail:halfcheetah td3:ant
#   ROW is a row's slug (lwail, td3, lwail-difference-input, pw-dice, ...: `lwail suite run
#   evidence --dry-run` lists them). Run two of these at once to use both cores.
# Each task's data is made once in the project's data home (.cache/, not committed): 1M random
# transitions and 10 stochastic episodes of the RL Zoo expert in ../shared (the release's rule
# then imitates the best of them). Runs land in results/evidence/quick/ROW/TASK/seed0/, their
# console logs (progress-bar frames dropped) in results/evidence/logs/. OUT=DIR writes elsewhere.
set -euo pipefail
cd "$(dirname "$0")/.."
LWAIL=${LWAIL:-.venv/bin/lwail}
EXPERTS=${EXPERTS:-../shared/data/experts}
OUT=${OUT:-results}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
logs=$OUT/evidence/logs
mkdir -p "$logs"

expert_zip() {
  case $1 in
    hopper) echo "$EXPERTS/tqc-Hopper-v3.zip" ;;
    halfcheetah) echo "$EXPERTS/tqc-HalfCheetah-v3.zip" ;;
    walker2d) echo "$EXPERTS/tqc-Walker2d-v3.zip" ;;
    ant) echo "$EXPERTS/trpo-Ant-v3.zip" ;;
    *) echo "bench/evidence.sh: no expert policy for task $1" >&2; exit 2 ;;
  esac
}

data_for() {
  local task=$1 home=${MINARI_DATASETS_PATH:-.cache/minari}
  # A lock per task: two lanes that need the same task's data make it once.
  exec 9>".cache/evidence-data-$task.lock"
  flock 9
  if [ ! -e "$home/lwail/$task/random-v0" ]; then
    $LWAIL data random "$task" --size 1000000 2>&1 |
      tr '\r' '\n' | grep --line-buffered -v -E '[0-9]+%\|' | tee "$logs/data-random-$task.log"
  fi
  if [ ! -e "$home/lwail/$task/expert-v0" ]; then
    $LWAIL data expert "$task" --policy "$(expert_zip "$task")" --episodes 10 --stochastic \
      2>&1 | tr '\r' '\n' | grep --line-buffered -v -E '[0-9]+%\|' | tee "$logs/data-expert-$task.log"
  fi
  flock -u 9
}

mkdir -p .cache
for pair in "$@"; do
  row=${pair%%:*} task=${pair#*:}
  data_for "$task"
  $LWAIL suite run evidence --executor serial --rows "$row" --tasks "$task" --out "$OUT" 2>&1 |
    tr '\r' '\n' | grep --line-buffered -v -E '[0-9]+%\|' | tee "$logs/$row-$task-s0.log"
done
