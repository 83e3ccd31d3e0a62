#!/usr/bin/env bash
# nerfstudio's own dataparser and depth loader (never a toolkit dependency) in a venv of their own, for
# benchmarks/nerfstudio_check.py: the CPU build of PyTorch 2.13.0, then nerfstudio and just what its
# `nerfstudio.data` import chain needs, without resolving nerfstudio's whole dependency tree (pip had not finished
# resolving it after 15 minutes here). Versions as installed and checked on 2026-12-17.
# Usage: benchmarks/peers/setup_nerfstudio.sh [VENV_DIR]   (default: benchmarks/.venv-nerfstudio)
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="${1:-$HERE/../.venv-nerfstudio}"
PY="${PYTHON:-python3}"
[ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q "torch==2.13.0" numpy
"$VENV/bin/python" -m pip install -q --no-deps nerfstudio==1.1.5 pillow==13.0.0 jaxtyping==0.3.11 \
  opencv-python-headless==5.1.0.95 viser==1.1.1 msgspec==0.23.0 websockets==17.4 zstandard==0.26.0 rich==15.0.0 \
  tensorboard==2.22.0 protobuf==7.37.0 absl-py==2.5.1
"$VENV/bin/python" -c 'from nerfstudio.data.dataparsers.nerfstudio_dataparser import NerfstudioDataParserConfig
from nerfstudio.data.utils.data_utils import get_depth_image_from_path; print("nerfstudio data loaders ok")'
