#!/usr/bin/env bash
# The test suite in the project's own virtual environment (created on first use).
# Extra arguments go to pytest, e.g.  scripts/test.sh -m slow   (the long checks)
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
cd "$ROOT"
exec "$VENV_PY" -m pytest "$@"
