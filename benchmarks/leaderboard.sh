#!/usr/bin/env bash
# The leaderboard from nothing: the protocol ground truth of the assets, the built-in methods, the paper's ablations
# (trajectory circular; zigzag step 30/90/120 -- 60 is `ours`), then `gceval leaderboard` and a screenshot of its
# page (headless Chromium from Debian's `chromium`, when installed). Same assets, split and seed: same numbers.
#
#   benchmarks/leaderboard.sh [REPORT] [ASSETS] [SPLIT]
#
# REPORT (default benchmarks/leaderboard) receives leaderboard.{md,html,tex,csv,json}, figures/ (PNG and PDF), and
# where Chromium / pdflatex are installed screenshot.png, page_check.json and leaderboard_tables.pdf; the
# runs go to $RUNS (default benchmarks/results/leaderboard_runs; the ground truth is rendered once and cached there).
# ASSETS defaults to ../shared/assets; SPLIT to none (every asset), or a splits.json whose test split is scored --
# benchmarks/leaderboard_subset.json holds three outfits for a quick look (the committed leaderboard is the full set of
# 16; its README states the machine and the wall time). PERF=1 also runs the performance benchmarks (each against its peer, side by side) and writes
# their printed ratios to REPORT/performance.txt (about an hour; the torch and Cycles peers need their setup scripts
# in benchmarks/peers/).
set -euo pipefail
cd "$(dirname "$0")/.."
REPORT="${1:-benchmarks/leaderboard}"
ASSETS="${2:-../shared/assets}"
SPLIT="${3:-none}"
RUNS="${RUNS:-benchmarks/results/leaderboard_runs}"
BIN="${BIN:-.venv/bin}"
run() { "$BIN/gceval" run --assets "$ASSETS" --split "$SPLIT" --out "$RUNS" --quiet "$@" | tail -1; }
for m in oracle ours mirror; do run --method "$m"; done
run --method ours --trajectory circular
for s in 30 90 120; do run --method ours --step-deg "$s"; done
# the main board: these runs only (RUNS may hold others, such as the held-out learned run below, which would shrink
# the common set); the ablation tables come from the runs' recorded options
"$BIN/gceval" leaderboard "$RUNS"/{oracle,ours,mirror,ours-circular,ours-step30,ours-step90,ours-step120} --out "$REPORT"
# the learned completers only on assets they never trained on (benchmarks/learned_split.json's test split: 6 outfits
# and their 3 format copies), beside the classical runs above, ranked on those common assets: REPORT/held_out/
# and the paper's ablations run again with the learned completers (their own ablation tables there)
HELD=(--completer learned --split benchmarks/learned_split.json)
run --method ours "${HELD[@]}"
run --method ours "${HELD[@]}" --trajectory circular
for s in 30 90 120; do run --method ours "${HELD[@]}" --step-deg "$s"; done
# the learned D_0 alone (the rest classical): the learned part that helps
run --method ours --depth-estimator learned --split benchmarks/learned_split.json
"$BIN/gceval" leaderboard "$RUNS"/{oracle,ours,mirror,ours-learned,ours-depth-learned,ours-learned-circular,ours-learned-step30,ours-learned-step90,ours-learned-step120} \
  --out "$REPORT/held_out"
if command -v chromium >/dev/null 2>&1; then
  # the page as a reader opens it (3D viewer on SwiftShader): full-page screenshot, console errors, the viewer's pixels
  "$BIN/python" scripts/page_check.py "$REPORT/leaderboard.html" "$REPORT/screenshot.png" > "$REPORT/page_check.json" \
    && echo "screenshot: $REPORT/screenshot.png (checks: $REPORT/page_check.json)" || echo "(page check failed)"
fi
if command -v pdflatex >/dev/null 2>&1; then
  # leaderboard.tex compiled as a paper would \input it: REPORT/leaderboard_tables.pdf
  TEX="$(mktemp -d)"
  cp "$REPORT/leaderboard.tex" "$TEX/"
  printf '\\documentclass{article}\n\\usepackage{booktabs,graphicx}\n\\begin{document}\n\\input{leaderboard.tex}\n\\end{document}\n' \
    > "$TEX/tables.tex"
  (cd "$TEX" && pdflatex -interaction=nonstopmode -halt-on-error tables.tex >/dev/null) \
    && cp "$TEX/tables.pdf" "$REPORT/leaderboard_tables.pdf" && echo "tables: $REPORT/leaderboard_tables.pdf" \
    || echo "(pdflatex failed on $REPORT/leaderboard.tex)"
  rm -rf "$TEX"
fi
if [ "${PERF:-0}" = 1 ]; then
  PY="$BIN/python"
  {
    for b in render_speed sampler_sweep cold_start metrics_speed simulate_speed eval_speed edit_speed engine_speed; do
      echo "## benchmarks/$b.py"; "$PY" "benchmarks/$b.py" 2>&1 | grep -v WARN || echo "(failed: $b)"; echo
    done
    if [ -x benchmarks/.venv-torch/bin/python ]; then
      echo "## benchmarks/dataset_speed.py"; benchmarks/.venv-torch/bin/python benchmarks/dataset_speed.py 2>&1 || true
    fi
  } > "$REPORT/performance.txt"
  echo "performance: $REPORT/performance.txt"
fi
