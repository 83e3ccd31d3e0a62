#!/usr/bin/env bash
# Separate venv holding Open3D (CPU build) for the point-to-mesh peer of benchmarks/metrics_speed.py:
# Open3D's RaycastingScene.compute_distance (Embree point queries, float32). Never a toolkit dependency.
# Usage: benchmarks/peers/setup_open3d.sh [VENV_DIR]   (default: benchmarks/.venv-o3d)
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="${1:-$HERE/../.venv-o3d}"
PY="${PYTHON:-python3}"
# open3d's wheel links libusb-1.0 (for its RealSense support), which minimal Debian images lack
if ! ldconfig -p 2>/dev/null | grep -q libusb-1.0; then
  SUDO=$( [ "$(id -u)" = 0 ] || echo sudo )
  $SUDO apt-get install -y -qq libusb-1.0-0
fi
[ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q "open3d-cpu==0.20.0" numpy
"$VENV/bin/python" -c 'import open3d; print("open3d", open3d.__version__)'
