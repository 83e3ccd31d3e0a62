#!/usr/bin/env bash
# A second Python environment, apart from gceval's venv, for the `command` method's test
# (tests/test_foreign.py): its own interpreter and site-packages with only what the toolkit's mirror method needs at
# the versions gceval's venv holds (so that its floats are the same), and none of Mitsuba, Dr.Jit, libigl or pymeshlab.
# The repository's source reaches it through PYTHONPATH given in the test's --command-env.
# Usage: tests/make_method_env.sh [VENV (default .venv)] [OUT (default build/method-venv)]
set -euo pipefail
MAIN=${1:-.venv}
OUT=${2:-build/method-venv}
PY=${PY:-python3}
pins=$("$MAIN/bin/python" -c "import numpy, scipy, PIL, yaml, trimesh; print(f'numpy=={numpy.__version__} scipy=={scipy.__version__} pillow=={PIL.__version__} pyyaml=={yaml.__version__} trimesh=={trimesh.__version__}')")
if [ -x "$OUT/bin/python" ] && "$OUT/bin/python" -c "import numpy, scipy, PIL, yaml, trimesh" 2>/dev/null; then
  echo "$OUT: present"; exit 0
fi
rm -rf "$OUT"
"$PY" -m venv "$OUT"
"$OUT/bin/pip" install -q $pins
echo "$OUT: made ($pins)"
