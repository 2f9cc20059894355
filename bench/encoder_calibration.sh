#!/usr/bin/env bash
# The encoder check's calibration (lwail/bundled/encoders/README.md): `lwail icvf check` on the authors'
# released encoders, on the 20k-step encoders this project bundled before (git history), on an
# untrained phi (an ICVF's init, seed 0), and on the 40k-step HalfCheetah one of
# results/checks/halfcheetah-icvf-budget/. Outputs: lwail/bundled/encoders/calibration/TASK-KIND.txt.
# Usage: bash bench/encoder_calibration.sh AUTHORS_ICVF_DIR [TASK ...]
#   AUTHORS_ICVF_DIR holds the authors' icvf_model/*.pt (JackyYang258/LWAIL; not committed here:
#   their repository states no license). Needs each task's random-v0 and expert-v0 datasets.
set -euo pipefail
cd "$(dirname "$0")/.."
authors=$1
shift
tasks=${*:-hopper halfcheetah walker2d}
work=.cache/calibration out=lwail/bundled/encoders/calibration
mkdir -p "$work" "$out"
export OMP_NUM_THREADS=1
for task in $tasks; do
  cp "$authors/$task.pt" "$work/$task-authors.pt"
  git show 0fdc158:encoders/$task-icvf.pt > "$work/$task-20k.pt"
  obs=$(.venv/bin/python -c "from lwail.tasks import get_task; print(get_task('$task').obs_dim)")
  .venv/bin/python -c "
from lwail.training.encoder_check import untrained_phi
from lwail.rl.icvf import save_encoder
save_encoder(untrained_phi($obs, (256, 256)), '$work/$task-init.pt', {'task': '$task', 'steps': 0})"
  kinds="authors 20k init"
  if [ "$task" = halfcheetah ]; then
    cp results/checks/halfcheetah-icvf-budget/halfcheetah-icvf-40k.pt "$work/$task-40k.pt"
    kinds="$kinds 40k"
  fi
  for kind in $kinds; do
    # exit 1 is the verdict "untrained", not a failure of the script
    .venv/bin/lwail icvf check "$work/$task-$kind.pt" --task "$task" > "$out/$task-$kind.txt" || true
  done
done
