#!/usr/bin/env bash
# Learning checks on Hopper at quick scale, seed 0, one expert trajectory
# rolled out from the RL Zoo TQC expert in ../shared (not committed).
# Usage: bash bench/learning_check.sh [METHOD ...]
#   default: lwail td3 bc gail; also: pwil wdail iqlearn
# Outputs: results/quick/METHOD/hopper/seed0/ and their console logs under results/quick/logs/.
set -euo pipefail
cd "$(dirname "$0")/.."
LWAIL=${LWAIL:-.venv/bin/lwail}
EXPERT=${EXPERT:-../shared/data/experts/tqc-Hopper-v3.zip}
# A private data home, so the check never reuses datasets made by hand.
export MINARI_DATASETS_PATH=$PWD/.cache/learning-check/minari
export LWAIL_CACHE=$PWD/.cache/learning-check
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
logs=results/quick/logs
mkdir -p "$logs"

# Data and encoder once; a rerun reuses them.
if [ ! -e "$MINARI_DATASETS_PATH/lwail/hopper/expert-v0" ]; then
  $LWAIL data random hopper --size 1000000 2>&1 | tee "$logs/data-random-hopper.log"
  $LWAIL data expert hopper --policy "$EXPERT" --episodes 10 --stochastic \
    2>&1 | tee "$logs/data-expert-hopper.log"
  $LWAIL icvf train hopper --scale quick 2>&1 | tee "$logs/icvf-hopper.log"
fi
# Methods to train, default the first four.
methods=${*:-lwail td3 bc gail}
for method in $methods; do
  $LWAIL train "$method" --task hopper --seed 0 --scale quick --force --threads 1 \
    2>&1 | tee "$logs/train-$method-hopper-s0.log"
done
