#!/usr/bin/env bash
# The main job: a default paper run (configs/paper.yaml: 32 learners x 1000 trials), writing
# TensorBoard logs, trials.csv, checkpoints and the paper's figures under runs/paper/version_N.
# Extra arguments go to `cerebtorch fit`, e.g.  scripts/main.sh --model.n_learners 8
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
# One torch/numba thread unless told otherwise: a trial is many small ops, and on a small shared
# CPU threads that wait for a descheduled partner make it several times slower
# (docs/performance.md). Set OMP_NUM_THREADS to use more.
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"
cd "$ROOT"
exec "$VENV/bin/cerebtorch" fit --config configs/paper.yaml "$@"
