#!/usr/bin/env bash
# Separate venv with nerfstudio (never a toolkit dependency) over the CPU build of PyTorch 2.13.0, to load a render
# folder with nerfstudio's own dataparser and depth loader (benchmarks/peers/check_nerfstudio.py).
# Usage: benchmarks/peers/setup_nerfstudio.sh [VENV_DIR]   (default: benchmarks/.venv-nerfstudio)
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="${1:-$HERE/../.venv-nerfstudio}"
PY="${PYTHON:-python3}"
[ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q "torch==2.13.0"
"$VENV/bin/python" -m pip install -q nerfstudio
"$VENV/bin/python" -c 'import nerfstudio, torch; print("nerfstudio ok, torch", torch.__version__)'
