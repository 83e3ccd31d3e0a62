#!/usr/bin/env bash
# Separate venv holding Blender-as-a-Python-module (bpy) for the Cycles peer of the render-speed benchmark.
# bpy pins its own numpy and needs Python 3.11, so it is kept out of the project's venv on purpose.
# Usage: benchmarks/peers/setup_cycles.sh [VENV_DIR]   (default: benchmarks/.venv-bpy)
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="${1:-$HERE/../.venv-bpy}"
BPY_VERSION="${BPY_VERSION:-4.2.23}"   # newest of the 4.2 LTS line on PyPI for cp311
PY="${PYTHON:-python3}"
"$PY" -c 'import sys; assert sys.version_info[:2] == (3, 11), f"bpy 4.2 wheels need Python 3.11, got {sys.version}"'
if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --upgrade pip >/dev/null
"$VENV/bin/python" -m pip install "bpy==$BPY_VERSION"
"$VENV/bin/python" -c 'import bpy; print("bpy", bpy.app.version_string, "at", bpy.__file__)'
