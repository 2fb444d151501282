#!/usr/bin/env bash
# The test suite in the project's own virtual environment (created on first use).
# Extra arguments go to pytest, e.g.  scripts/test.sh -m slow   (the long checks)
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
# One torch/numba thread unless told otherwise: a trial is many small ops, and on a small shared
# CPU threads that wait for a descheduled partner make it several times slower
# (docs/performance.md). Set OMP_NUM_THREADS to use more.
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"
cd "$ROOT"
exec "$VENV_PY" -m pytest "$@"
