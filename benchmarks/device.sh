#!/usr/bin/env bash
# Issue 12's whole measurement on the lent 16-core device, in one call of the device tool:
#
#   run(command="bash benchmarks/device.sh", carry=["wheelhouse"], timeout_s=540)
#
# 1. installs evoes offline into a venv beside the device's torch, from wheelhouse/
#    (filled here by `bash benchmarks/device.sh --wheelhouse`, from benchmarks/device-requirements.txt);
# 2. scaling: HalfCheetah preset, population 1,024, horizon 1,000, the default engine, at 1, 2, 4,
#    8 and 16 workers in one run beside the physics ceiling at 16 processes (benchmarks.scaling);
# 3. with the time left (ANT_SECONDS), one seed of the ant experiment: MaxEnt at population 1,000 x
#    horizon 1,000 on every core, checkpointed after every generation under $OUT/ant-maxent. To go on
#    in a second lease (the ant run only), carry the returned folder back: ANT_FROM=runs/device/ant-maxent
#    (an ignored path), with carry=["wheelhouse", "runs/device"].
#
# Everything it writes lands in $OUT: versions.txt, scaling.jsonl, ant-maxent/ (config, history.jsonl,
# checkpoint.pt, bcs/) and ant-rings.jsonl (sectors beyond r and interior share per generation).
# The heat-map is drawn here afterwards: `evoes plot runs/device/ant-maxent`.
# Rehearsed on 2 cores (Python 3.11, an existing VENV holding only torch, cp311 wheels of the same pins):
#   WORKERS="1 2" POPULATION=16 HORIZON=50 ANT_POPULATION=8 ANT_HORIZON=20 ANT_SECONDS=20 ANT_WORKERS=2 \
#   VENV=/tmp/py311-torch WHEELS=/tmp/wh311 OUT=/tmp/device-out bash benchmarks/device.sh
set -euo pipefail
cd "$(dirname "$0")/.."

if [[ "${1:-}" == "--wheelhouse" ]]; then
  # The cp312 manylinux wheels for the device, and numpy as a fallback (about 53 MB in all).
  python3 -m pip download --quiet --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --abi cp312 --platform manylinux2014_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux_2_28_x86_64 \
    -d wheelhouse -r benchmarks/device-requirements.txt numpy==2.4.6
  du -sh wheelhouse
  exit 0
fi

: "${OUT:?OUT must name the folder whose files come back}"
WHEELS=${WHEELS:-wheelhouse}
VENV=${VENV:-/tmp/evoes-device}
WORKERS=${WORKERS:-"1 2 4 8 16"}
POPULATION=${POPULATION:-1024}
HORIZON=${HORIZON:-1000}
ANT_POPULATION=${ANT_POPULATION:-1000}
ANT_HORIZON=${ANT_HORIZON:-1000}
ANT_SECONDS=${ANT_SECONDS:-240}
ANT_WORKERS=${ANT_WORKERS:-$(nproc)}
PYTHON=${PYTHON:-python3}
log() { echo "[device.sh $(date -u +%T)] $*" | tee -a "$OUT/device.log"; }

PY="$VENV/bin/python"
if [[ ! -x "$PY" ]]; then
  log "venv at $VENV with $($PYTHON --version) and the system's torch"
  "$PYTHON" -m venv --system-site-packages "$VENV"
fi
pip_offline() { "$PY" -m pip install --quiet --no-index --no-deps --find-links "$WHEELS" "$@"; }
"$PY" -c "import numpy" 2>/dev/null || pip_offline numpy
pip_offline -r benchmarks/device-requirements.txt
pip_offline --no-build-isolation -e .
"$PY" - > "$OUT/versions.txt" <<'EOF'
import os, platform, numpy, torch, mujoco, gymnasium, evoes
print(f"python {platform.python_version()} cpus {os.cpu_count()} affinity {len(os.sched_getaffinity(0))}")
print(f"torch {torch.__version__} numpy {numpy.__version__} mujoco {mujoco.__version__} gymnasium {gymnasium.__version__} evoes {evoes.__version__}")
EOF
cat "$OUT/versions.txt"

if [[ -z "${ANT_FROM:-}" ]]; then
  log "scaling at workers $WORKERS, population $POPULATION, horizon $HORIZON"
  # shellcheck disable=SC2086
  "$PY" -m benchmarks.scaling --workers $WORKERS --population "$POPULATION" --horizon "$HORIZON" | tee "$OUT/scaling.jsonl"
fi

RUN="$OUT/ant-maxent"
if [[ -n "${ANT_FROM:-}" ]]; then
  log "ant: going on from $ANT_FROM for $ANT_SECONDS s"
  cp -r "$ANT_FROM" "$RUN"
  "$PY" -m evoes resume "$RUN" --workers "$ANT_WORKERS" --quiet
else
  log "ant: MaxEnt, population $ANT_POPULATION x horizon $ANT_HORIZON, $ANT_WORKERS workers, for $ANT_SECONDS s"
  "$PY" -m evoes train configs/ant.yaml --set strategy.population_size="$ANT_POPULATION" --set horizon="$ANT_HORIZON" \
    --set workers="$ANT_WORKERS" --set seconds="$ANT_SECONDS" --out "$RUN" --quiet
fi
"$PY" - "$RUN" > "$OUT/ant-rings.jsonl" <<'EOF'
import json, sys
from benchmarks import suite
from evoes.metrics import read_history
run = sys.argv[1]
bcs, _ = suite.load_bcs(run)
records = read_history(run)
for record, bc in zip(records, bcs):
    print(json.dumps({"generation": record["generation"], "samples": len(bc), "max_distance": suite.max_distance(bc),
                      **suite.two_d_coverage(bc, 10.0), "seconds": record.get("seconds"), "env_steps": record["env_steps"]}))
EOF
tail -n 3 "$OUT/ant-rings.jsonl"
log "done"
