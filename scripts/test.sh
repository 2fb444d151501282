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
# With no arguments: the default suite on CEREBTORCH_TEST_WORKERS processes (default 2, pytest-xdist;
# 1 runs it in this process), a test file per worker at a time, so that a file's module fixtures
# are built once. Arguments are passed to pytest as they are (add -n N yourself to spread them).
if [ "$#" -eq 0 ]; then
  WORKERS="${CEREBTORCH_TEST_WORKERS:-2}"
  if [ "$WORKERS" != "1" ]; then
    exec "$VENV_PY" -m pytest -n "$WORKERS" --dist loadfile
  fi
fi
exec "$VENV_PY" -m pytest "$@"
