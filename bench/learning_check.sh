#!/usr/bin/env bash
# Learning check of issue 3: LWAIL and TD3-on-the-true-reward on Hopper at quick scale, seed 0,
# one expert trajectory rolled out from the RL Zoo TQC expert in ../shared (not committed).
# Usage: bash bench/learning_check.sh   (about an hour per run on one core of a 2-core machine)
# Outputs: results/quick/{lwail,td3}/hopper/seed0/ and their console logs.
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

$LWAIL data random hopper --size 1000000 2>&1 | tee "$logs/data-random-hopper.log"
$LWAIL data expert hopper --policy "$EXPERT" --episodes 10 --stochastic --overwrite \
  2>&1 | tee "$logs/data-expert-hopper.log"
$LWAIL icvf train hopper --scale quick --force 2>&1 | tee "$logs/icvf-hopper.log"
what=${1:-both}
if [ "$what" != td3 ]; then
  $LWAIL train lwail --task hopper --seed 0 --scale quick --force \
    2>&1 | tee "$logs/train-lwail-hopper-s0.log"
fi
if [ "$what" != lwail ]; then
  $LWAIL train td3 --task hopper --seed 0 --scale quick --force \
    2>&1 | tee "$logs/train-td3-hopper-s0.log"
fi
