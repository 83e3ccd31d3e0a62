"""The README runs as written: every ``bash`` and ``python`` block of its Usage section, in order, in a temporary
directory, with the venv's commands on the path and the checkout on PYTHONPATH (the plug-in example is named as
``examples.plugin_completer:...``). The set-up block (``make demo``, ``make test``) is what CI runs: here it is
checked that both targets exist and that ``.ci/run`` calls them."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

BLOCK = re.compile(r"^```(bash|python)\n(.*?)^```", re.S | re.M)


def readme_blocks() -> list[tuple[str, str]]:
    return BLOCK.findall((ROOT / "README.md").read_text(encoding="utf-8"))


def test_setup_block_is_what_ci_runs():
    setup = [b for lang, b in readme_blocks() if lang == "bash" and b.lstrip().startswith("make ")]
    assert len(setup) == 1, "one set-up block"
    targets = [line.split()[1] for line in setup[0].splitlines() if line.startswith("make ")]
    assert targets == ["demo", "test"]
    makefile = (ROOT / "Makefile").read_text()
    ci = (ROOT / ".ci/run").read_text()
    for t in targets:
        assert re.search(rf"^{t}:", makefile, re.M), f"Makefile has no target {t}"
        assert f"make {t}" in ci, f".ci/run does not run make {t}"


@pytest.mark.slow  # every README block in order, ~90 s (make test-slow; CI)
def test_usage_blocks_run_as_written(tmp_path):
    blocks = [(lang, b) for lang, b in readme_blocks() if not b.lstrip().startswith("make ")]
    assert sum(lang == "bash" for lang, _ in blocks) >= 2 and sum(lang == "python" for lang, _ in blocks) >= 1
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
           "PYTHONPATH": str(ROOT)}
    for n, (lang, body) in enumerate(blocks):
        cmd = ["bash", "-euo", "pipefail", "-c", body] if lang == "bash" else [sys.executable, "-c", body]
        r = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
        print(f"--- README block {n} ({lang}) ---\n{r.stdout[-1500:]}")
        assert r.returncode == 0, f"README block {n} ({lang}) failed:\n{body}\n--- stderr ---\n{r.stderr[-3000:]}"
    # what the blocks promise is there
    for rel in ("out/render/splits.json", "out/pairs/splits.json", "out/pairs/index.jsonl", "out/tshirt_steps.png",
                "out/results/mirror/summary.json", "out/results/precomputed-mirror/summary.json",
                "out/results/ours-image-NearestColourCompleter/summary.json"):
        assert (tmp_path / rel).is_file(), rel
