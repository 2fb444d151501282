#!/usr/bin/env bash
# The GPU run in one go: the CUDA tests (-m gpu: whole trials on CUDA against the CPU, noisy and
# noise-free), then `cerebtorch bench --device cuda` up to B = 16,384 noise-free and with sensory
# noise (peak memory is the allocator's peak), all written to one JSON.
#
#   bash scripts/gpu_check.sh [OUT.json]      (default gpu_check.json; PYTHON=... picks the interpreter)
#
# On a machine without CUDA it says so and exits 0 having run nothing.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
OUT=${1:-gpu_check.json}
SIZES=${GPU_BATCH_SIZES:-1,256,1024,4096,16384}

if ! "$PY" -c 'import sys, torch; sys.exit(0 if torch.cuda.is_available() else 1)'; then
    echo "gpu_check: skipped: CUDA is not available here (torch $("$PY" -c 'import torch; print(torch.__version__)')); no GPU number was measured"
    exit 0
fi

WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
set +e
"$PY" -m pytest -q -p no:cacheprovider -m gpu tests/ > "$WORK/tests.log" 2>&1
TESTS_RC=$?
set -e
tail -n 3 "$WORK/tests.log"
for case in none sensory; do
    echo "gpu_check: cerebtorch bench --device cuda --noise $case --batch-sizes $SIZES" >&2
    "$PY" -m cerebtorch bench --device cuda --noise "$case" --batch-sizes "$SIZES" --trials 10 --json \
        > "$WORK/bench_$case.json"
done
"$PY" - "$WORK" "$OUT" "$TESTS_RC" <<'PYEOF'
import json, sys
work, out, rc = sys.argv[1], sys.argv[2], int(sys.argv[3])
with open(f"{work}/tests.log") as f:
    tail = f.read().strip().splitlines()[-3:]
report = {"tests": {"command": "pytest -m gpu tests/", "returncode": rc, "summary": tail},
          "bench": {case: json.load(open(f"{work}/bench_{case}.json")) for case in ("none", "sensory")}}
with open(out, "w") as f:
    json.dump(report, f, indent=1)
for case, b in report["bench"].items():
    for r in b["results"]:
        if r.get("error"):
            print(f"{case:8s} B={r['B']:6d}  error: {r['error']}")
        else:
            print(f"{case:8s} B={r['B']:6d}  {r['learner_trials_per_s']:10.0f} learner-trials/s  "
                  f"peak {r['peak_mem_mb']:8.0f} MB")
print(f"gpu_check: wrote {out} (tests returncode {rc})")
PYEOF
exit "$TESTS_RC"
