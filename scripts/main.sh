#!/usr/bin/env bash
# The main job: a default paper run (configs/paper.yaml: 32 learners x 1000 trials), writing
# TensorBoard logs, trials.csv, checkpoints and the paper's figures under runs/paper/version_N.
# Extra arguments go to `cerebtorch fit`, e.g.  scripts/main.sh --model.n_learners 8
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
cd "$ROOT"
exec "$VENV/bin/cerebtorch" fit --config configs/paper.yaml "$@"
