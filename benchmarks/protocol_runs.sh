#!/usr/bin/env bash
# The built-in methods under the default protocol on the shared assets: per-asset and mean figures as gceval prints
# them, the contact sheets in RESULTS/NAME/sheet.png. Usage: benchmarks/protocol_runs.sh [RESULTS] [ASSETS]
# (defaults: benchmarks/results/protocol, ../shared/assets). The ground truth is rendered once and shared.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-benchmarks/results/protocol}"
ASSETS="${2:-../shared/assets}"
BIN="${BIN:-.venv/bin}"
for m in oracle ours mirror; do
  "$BIN/gceval" run --method "$m" --assets "$ASSETS" --out "$OUT" --quiet
done
