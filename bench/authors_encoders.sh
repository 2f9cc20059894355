#!/usr/bin/env bash
# LWAIL at quick scale on the authors' released ICVF encoders, the external reference of our own
# (results/quick/README.md): the same run as the evidence grid's `lwail` row but for
# `--encoder PATH`. Runs land in results/quick/lwail-authors-encoder/TASK/seed0.
# Usage: bash bench/authors_encoders.sh AUTHORS_ICVF_DIR [TASK ...]   (default: hopper
#   halfcheetah walker2d; their ant.pt takes Ant-v2's 111-dim observation, which no task has)
#   AUTHORS_ICVF_DIR holds icvf_model/*.pt of JackyYang258/LWAIL, as a user downloads them (not
#   committed here: their repository states no license). Needs the data bench/evidence.sh makes.
set -euo pipefail
cd "$(dirname "$0")/.."
authors=$1
shift
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
mkdir -p results/quick/logs
for task in ${*:-hopper halfcheetah walker2d}; do
  .venv/bin/lwail train lwail --task "$task" --seed 0 --scale quick --threads 1 \
    --encoder "$authors/$task.pt" --out "results/quick/lwail-authors-encoder/$task/seed0" 2>&1 |
    tr '\r' '\n' | grep --line-buffered -v -E '[0-9]+%\|' |
    tee "results/quick/logs/train-lwail-authors-encoder-$task-s0.log"
done
