#!/usr/bin/env bash
# Data for issue 22's Ant observation check: the 27-dim task's random data, ICVF (quick budget)
# and expert episodes, beside the 105-dim task's random data and expert episodes.
set -euo pipefail
cd "$(dirname "$0")/../../.."
log_to() { tr '\r' '\n' | grep --line-buffered -v -E '[0-9]+%\|' | tee "$1"; }
here=results/checks/ant-observation
export OMP_NUM_THREADS=1
for task in ant ant-no-contacts; do
  .venv/bin/lwail data random $task --size 1000000 2>&1 | log_to $here/data-random-$task.log
  .venv/bin/lwail data expert $task --policy ../shared/data/experts/trpo-Ant-v3.zip \
    --episodes 10 --stochastic 2>&1 | log_to $here/data-expert-$task.log
done
.venv/bin/lwail icvf train ant-no-contacts --scale quick 2>&1 |
  log_to $here/icvf-ant-no-contacts.log
