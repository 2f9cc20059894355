#!/usr/bin/env bash
# Learning check of the opt-in matmul_precision=medium: LWAIL on Hopper at demo scale,
# 5 seeds in one process, at full float32 ('highest', the default) and at 'medium' (bfloat16
# products), side by side on the two cores. Uses the demo's data home (.cache/demo, made by
# `make demo`: random data, ICVF phi, the bundled expert's demonstration).
# Outputs: results/checks/issue4-precision/{highest,medium}/seedN, their logs, SUMMARY.md.
set -euo pipefail
cd "$(dirname "$0")/.."
out=results/checks/issue4-precision
mkdir -p "$out"
export MINARI_DATASETS_PATH=$PWD/.cache/demo/minari LWAIL_CACHE=$PWD/.cache/demo OMP_NUM_THREADS=1
encoder=.cache/demo/encoders/hopper/icvf-2000steps-50000random-256x256.pt
core=0
for precision in highest medium; do
  taskset -c $core .venv/bin/lwail train lwail --task hopper --scale demo --seeds 0-4 \
    --threads 1 --encoder "$encoder" --set matmul_precision=$precision \
    --out "$out/$precision" > "$out/$precision.log" 2>&1 &
  core=$((core + 1))
done
wait
.venv/bin/python bench/precision_summary.py "$out" | tee "$out/SUMMARY.md"
