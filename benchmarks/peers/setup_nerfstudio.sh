#!/usr/bin/env bash
# nerfstudio (never a toolkit dependency) in the torch peer venv (setup_torch.sh: the CPU build of PyTorch 2.13.0 and
# this package), to load a render folder with nerfstudio's own dataparser and depth loader.
# Usage: benchmarks/peers/setup_nerfstudio.sh [VENV_DIR]   (default: benchmarks/.venv-nerfstudio)
# Tried here (2 shared cores): pip had not finished resolving nerfstudio's dependencies after 15 minutes, so the
# check stands on nerfstudio's loading code instead (tests/test_export.py::test_render_folder_is_nerfstudio_ready).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="${1:-$HERE/../.venv-nerfstudio}"
"$HERE/setup_torch.sh" "$VENV"
"$VENV/bin/python" -m pip install -q nerfstudio
"$VENV/bin/python" -c 'import nerfstudio.data.utils.data_utils; print("nerfstudio ok")'
