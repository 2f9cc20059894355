#!/usr/bin/env bash
# The check of each bundled 200k-step encoder, beside the calibration's rows
# (lwail/bundled/encoders/README.md): `lwail icvf check` writes its record beside the encoder
# (<task>-icvf.check.json, what `lwail train` reads) and its table to calibration/TASK-200k.txt.
# Usage: bash bench/bundled_checks.sh TASK [TASK ...]; then python bench/encoder_table.py.
# Needs each task's random-v0 and expert-v0 datasets (bench/evidence.sh makes them).
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1
for task in "$@"; do
  # exit 1 is the verdict "untrained", not a failure of the script
  .venv/bin/lwail icvf check "lwail/bundled/encoders/$task-icvf.pt" --task "$task" \
    > "lwail/bundled/encoders/calibration/$task-200k.txt" || true
done
