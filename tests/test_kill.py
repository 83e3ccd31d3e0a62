"""kill -9 at random moments: after each resume every file is byte-identical to an uninterrupted run, the index lists
every asset, and no temporary file is left (render with one and two workers, and simulate)."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, tree_bytes

FLAGS = ["--resolution", "32", "--spp", "2", "--random-views", "1", "--quiet"]


def _tree(root: Path) -> dict[str, bytes]:
    """Every file but the derived index (compared through its asset list) and the dataset card (it names the output
    folder in its command); meta.json without timings."""
    return tree_bytes(root, ("timings", "seconds"), skip=("index.json", "README.md"))


def _cli(*args) -> list[str]:
    return [sys.executable, "-m", "gcdata.cli", *map(str, args)]


def _kill_then_resume(cmd: list[str], delay: float) -> tuple[bool, subprocess.CompletedProcess]:
    """Start ``cmd`` in its own process group, SIGKILL the group after ``delay`` s, then run it to completion."""
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        p.wait(timeout=delay)
        killed = False
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
        killed = True
    return killed, subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    from gcdata.samples import write_samples

    root = tmp_path_factory.mktemp("kill")
    write_samples(root / "assets", names=["tshirt", "skirt"])
    t = time.perf_counter()
    r = subprocess.run(_cli("render", root / "assets", root / "ref", *FLAGS), cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    render_s = time.perf_counter() - t
    t = time.perf_counter()
    r = subprocess.run(_cli("simulate", root / "ref", root / "ref_pairs", "--random-views", "1", "--quiet"), cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    return root, render_s, time.perf_counter() - t


def _check(out: Path, ref: Path, index_kind: str) -> None:
    a, b = _tree(out), _tree(ref)
    assert a.keys() == b.keys(), {"only after the resume": sorted(set(a) - set(b)),
                                  "only in the uninterrupted run": sorted(set(b) - set(a))}
    for k in a:
        assert a[k] == b[k], f"{k} differs after the resume"
    temps = [p for p in out.rglob(".*") if p.is_file()]
    assert not temps, f"temporary files left: {temps}"
    if index_kind == "render":
        index = json.loads((out / "index.json").read_text())
        assert sorted(index["assets"]) == sorted(p.parent.name for p in ref.glob("*/meta.json"))
    else:
        lines = (out / "index.jsonl").read_text().splitlines()
        assert lines == (ref / "index.jsonl").read_text().splitlines()


def test_render_killed_at_random_moments(inputs, tmp_path):
    root, render_s, _ = inputs
    rng = np.random.default_rng(11)
    kills = 0
    for trial in range(6):
        workers = 1 + trial % 2
        out = tmp_path / f"t{trial}"
        delay = float(rng.uniform(0.3, max(render_s, 1.0)))
        killed, r = _kill_then_resume(_cli("render", root / "assets", out, *FLAGS, "--workers", workers), delay)
        assert r.returncode == 0, r.stdout + r.stderr
        kills += killed
        _check(out, root / "ref", "render")
        print(f"[kill] render workers={workers} killed after {delay:.2f} s: {'killed' if killed else 'finished first'}, "
              f"resume: {r.stdout.strip().splitlines()[0]}")
    assert kills >= 4, f"only {kills} of 6 runs were killed before they finished"


def test_simulate_killed_at_random_moments(inputs, tmp_path):
    root, _, simulate_s = inputs
    rng = np.random.default_rng(12)
    kills = 0
    for trial in range(5):
        out = tmp_path / f"s{trial}"
        delay = float(rng.uniform(0.3, max(simulate_s, 1.0)))
        killed, r = _kill_then_resume(_cli("simulate", root / "ref", out, "--random-views", "1", "--quiet"), delay)
        assert r.returncode == 0, r.stdout + r.stderr
        kills += killed
        _check(out, root / "ref_pairs", "pairs")
        print(f"[kill] simulate killed after {delay:.2f} s: {'killed' if killed else 'finished first'}, "
              f"resume: {r.stdout.strip().splitlines()[0]}")
    assert kills >= 3


def test_index_is_rebuilt_from_the_markers(inputs, tmp_path):
    """A lost or stale index costs nothing: every run rebuilds it, and simulate does not need it."""
    import shutil

    root, _, _ = inputs
    shutil.copytree(root / "ref", tmp_path / "r")
    (tmp_path / "r/index.json").unlink()
    r = subprocess.run(_cli("simulate", tmp_path / "r", tmp_path / "p", "--random-views", "1", "--quiet"), cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0 and "2 simulated" in r.stdout, r.stdout + r.stderr
    r = subprocess.run(_cli("render", root / "assets", tmp_path / "r", *FLAGS), cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0 and "2 already complete" in r.stdout
    assert len(json.loads((tmp_path / "r/index.json").read_text())["assets"]) == 2
