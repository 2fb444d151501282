#!/usr/bin/env bash
# Create or reuse the project's virtual environment (.venv) and install cerebtorch into it.
#
# torch is installed first and pinned, because an open torch requirement resolved into an empty
# environment pulls a multi-GB CUDA build. Override for another platform or a GPU build:
#   CEREBTORCH_TORCH_SPEC="torch==2.13.0" (default)   e.g. CEREBTORCH_TORCH_SPEC="torch"
#   CEREBTORCH_EXTRAS="test"                            which pyproject extras to install
# Sourcing this file leaves VENV_PY pointing at the environment's python.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${CEREBTORCH_VENV:-$ROOT/.venv}"
TORCH_SPEC="${CEREBTORCH_TORCH_SPEC:-torch==2.13.0}"
EXTRAS="${CEREBTORCH_EXTRAS:-test}"
PYTHON="${PYTHON:-python3}"

if [ ! -x "$VENV/bin/python" ]; then
  echo "[bootstrap] creating virtual environment in $VENV"
  "$PYTHON" -m venv "$VENV"
fi
VENV_PY="$VENV/bin/python"

stamp="$VENV/.cerebtorch-installed"
want="$(cat "$ROOT/pyproject.toml" "$ROOT/scripts/bootstrap.sh" | sha256sum | cut -d' ' -f1) $TORCH_SPEC $EXTRAS"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "[bootstrap] installing $TORCH_SPEC and cerebtorch[$EXTRAS] (first run takes a few minutes)"
  "$VENV_PY" -m pip install --quiet --upgrade pip
  "$VENV_PY" -m pip install --quiet "$TORCH_SPEC"
  "$VENV_PY" -m pip install --quiet -e "$ROOT[$EXTRAS]"
  echo "$want" > "$stamp"
fi
export VENV_PY
