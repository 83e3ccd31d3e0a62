#!/usr/bin/env bash
# Self-check / demo of the Cycles peer on a real garment: normalise it, build two cameras (azimuth 0 and 90,
# distance 2, fov_x 40, 512x512), render at 32 spp and check the output against gcdata's camera model.
# Usage: benchmarks/peers/demo_cycles.sh [GARMENT.obj] [WORKDIR]
#   env: PROJECT_PY (python with trimesh; default /work/main/.venv/bin/python or .venv/bin/python),
#        BPY_PY (default benchmarks/.venv-bpy/bin/python; created by setup_cycles.sh when missing),
#        SPP (32), THREADS (0 = all cores), AZIMUTHS (0,90)
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
GARMENT="${1:-/work/shared/assets/garments/female_casualsuit01/female_casualsuit01.obj}"
WORK="${2:-$(mktemp -d /tmp/cycles_demo.XXXXXX)}"
if [ -z "${PROJECT_PY:-}" ]; then
  if [ -x "$ROOT/.venv/bin/python" ]; then PROJECT_PY="$ROOT/.venv/bin/python"; else PROJECT_PY=/work/main/.venv/bin/python; fi
fi
BPY_PY="${BPY_PY:-$ROOT/benchmarks/.venv-bpy/bin/python}"
[ -x "$BPY_PY" ] || "$HERE/setup_cycles.sh"
mkdir -p "$WORK"
"$PROJECT_PY" "$HERE/cycles_demo_inputs.py" "$GARMENT" "$WORK/in" --size 512 --fov 40 --distance 2 --azimuths "${AZIMUTHS:-0,90}"
"$BPY_PY" "$HERE/cycles_render.py" --mesh "$WORK/in/garment.obj" --cameras "$WORK/in/cams.json" \
  --spp "${SPP:-32}" --threads "${THREADS:-0}" --out "$WORK/out" --timings "$WORK/timings.json" > "$WORK/render.log" 2>&1 \
  || { tail -40 "$WORK/render.log"; exit 1; }
grep -E '^(az[0-9]+|\{)' "$WORK/render.log" || true
"$PROJECT_PY" "$HERE/check_cycles.py" --mesh "$WORK/in/garment.obj" --cameras "$WORK/in/cams.json" --out "$WORK/out"
echo "images: $WORK/out  timings: $WORK/timings.json"
