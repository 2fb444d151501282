#!/usr/bin/env bash
# Set up the benchmark peers (Brian2, BindsNET) in their own venv, beside cerebtorch.
#
# Why a separate venv: Brian2 2.9+ fails on numpy 2.4 (ndarray.ptp removed), so the peers need
# numpy < 2.4; BindsNET 0.3.4 declares torch>=2.14 and needs torchvision, whose wheel does not
# import beside torch 2.13 CPU, so it is installed with --no-deps and its torchvision imports
# are met by a stand-in module (cerebtorch/bench/peers.py installs it before importing bindsnet).
# Nothing here is a dependency of cerebtorch or of its default tests.
#
# usage: bash scripts/peers_env.sh            # creates .venv/peers (inside the ignored .venv/)
#        .venv/peers/bin/cerebtorch bench --peers --batch-sizes 1,32,256
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${CEREBTORCH_PEERS_VENV:-.venv/peers}"
TORCH_SPEC="${CEREBTORCH_TORCH_SPEC:-torch==2.13.0}"
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
PIP="$VENV/bin/pip"
"$PIP" install -q "$TORCH_SPEC"
"$PIP" install -q "numpy<2.4" "brian2>=2.9" cython setuptools
"$PIP" install -q -e ".[peers]"
# BindsNET without its declared deps (torch>=2.14, torchvision); its real run-time deps:
"$PIP" install -q --no-deps "bindsnet==0.3.4" || echo "peers_env: bindsnet did not install; the benchmark will say so"
"$PIP" install -q scipy matplotlib tqdm pandas scikit-learn opencv-python-headless foolbox 2>/dev/null \
  || "$PIP" install -q scipy matplotlib tqdm pandas scikit-learn || true
"$VENV/bin/python" - <<'PY'
import numpy, torch
print("peers venv: numpy", numpy.__version__, "torch", torch.__version__)
try:
    import brian2; print("brian2", brian2.__version__)
except Exception as e: print("brian2 not importable:", e)
PY
