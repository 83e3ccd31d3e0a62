#!/usr/bin/env bash
# Separate venv with the CPU build of PyTorch 2.13.0 and this package, for the DataLoader throughput of
# benchmarks/dataset_speed.py (and the torch `lpips` reference of metrics_speed.py). Torch is never a toolkit
# dependency. Usage: benchmarks/peers/setup_torch.sh [VENV_DIR]   (default: benchmarks/.venv-torch)
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="${1:-$HERE/../.venv-torch}"
PY="${PYTHON:-python3}"
[ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q "torch==2.13.0"
"$VENV/bin/python" -m pip install -q -e "$HERE/../.."
"$VENV/bin/python" -c 'import torch, gcdata; print("torch", torch.__version__, "gcdata", gcdata.__version__)'
