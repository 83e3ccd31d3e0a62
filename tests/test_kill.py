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


@pytest.mark.slow  # make test-slow (CI): keeps make test under 10 minutes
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


# -- a killed re-run under other settings, concurrent writers ------------------------------------------------------
SMALL = {"resolution": 64, "spp": 2, "random_views": 1}


def _start(cmd: list[str]) -> subprocess.Popen:
    return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _rewritten(folder: Path, since: float) -> bool:
    """Whether a file under ``folder`` is newer than ``since``, or one vanished while it was looked at (the run is
    replacing the folder: it has begun rewriting; a loaded machine makes that race likely)."""
    try:
        return folder.is_dir() and any(f.stat().st_mtime > since for f in folder.rglob("*") if f.is_file())
    except FileNotFoundError:
        return True


def _kill_once_rewriting(p: subprocess.Popen, folder: Path, since: float, timeout: float = 120.0) -> None:
    """SIGKILL ``p`` (its process group) as soon as a file under ``folder`` is newer than ``since``: the run has
    begun rewriting that asset. Fails the test if it finished first."""
    deadline = time.time() + timeout
    while time.time() < deadline and p.poll() is None:
        if _rewritten(folder, since):
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
            return
        time.sleep(0.02)
    raise AssertionError(f"the run ended (or stalled) before it rewrote {folder}: {p.communicate()}")


def _same_tree(a: dict, b: dict) -> None:
    assert a.keys() == b.keys(), {"only now": sorted(set(a) - set(b)), "only before": sorted(set(b) - set(a))}
    assert [k for k in a if a[k] != b[k]] == []


@pytest.fixture(scope="module")
def garment(tmp_path_factory):
    from gcdata.samples import write_samples

    root = tmp_path_factory.mktemp("rerun")
    write_samples(root / "assets", names=["tshirt"])
    return root


def test_render_killed_under_other_settings_leaves_no_stale_marker(garment, tmp_path, capsys):
    """Render X; a re-run under other settings (Y) is killed once it rewrites the asset -- meanwhile a second
    writer into the same folder is refused, naming the first; then X again: the asset is rendered again (its
    marker went before Y's first file), byte for byte as the first X run, and the dead run's lock is taken over."""
    from gcdata.locking import LOCK_FILE
    from gcdata.render import load_render_config, render_dataset

    out = tmp_path / "r"
    x = load_render_config(None, SMALL)
    s = render_dataset([garment / "assets"], out, x, show_progress=False)
    assert s.ok and s.done == ["tshirt"], s.text()
    first = _tree(out)
    since = max(p.stat().st_mtime for p in out.rglob("*") if p.is_file())
    y = _start(_cli("render", garment / "assets", out, "--resolution", "64", "--spp", "1024", "--random-views", "6"))
    deadline = time.time() + 60
    while not (out / LOCK_FILE).is_file() or y.pid != json.loads((out / LOCK_FILE).read_text() or "{}").get("pid"):
        assert time.time() < deadline and y.poll() is None, "the run never took the lock"
        time.sleep(0.02)
    second = subprocess.run(_cli("render", garment / "assets", out, *FLAGS), cwd=ROOT, capture_output=True, text=True)
    assert second.returncode == 2 and f"pid {y.pid}" in second.stderr and "Traceback" not in second.stderr
    assert len(second.stderr.strip().splitlines()) == 1, second.stderr
    print(f"[kill] concurrent render refused: {second.stderr.strip()}")
    _kill_once_rewriting(y, out / "tshirt", since)
    assert not (out / "tshirt/meta.json").exists(), "the killed run left a marker over the files it rewrote"
    capsys.readouterr()
    s = render_dataset([garment / "assets"], out, x, show_progress=False)
    err = capsys.readouterr().err
    assert s.ok and s.done == ["tshirt"], s.text()
    assert f"taking over the output lock of pid {y.pid}" in err and "no longer running" in err, err
    _same_tree(_tree(out), first)
    assert not [p for p in out.rglob(".*") if p.is_file()], "temporary or lock files left"
    print(f"[kill] render X, Y killed mid-asset, X: re-rendered, same bytes; {err.strip()}")


def test_simulate_killed_under_other_settings_leaves_no_stale_marker(garment, tmp_path):
    """The same for simulate: X, then another splat radius killed once it rewrites the pairs, then X: redone, the
    same files and index as the first X run. ``simulate D D`` and an output inside the input are refused."""
    from gcdata.render import load_render_config, render_dataset
    from gcdata.simulate import load_simulate_config, simulate_dataset

    assert render_dataset([garment / "assets"], tmp_path / "r", load_render_config(None, SMALL), False).ok
    pairs = tmp_path / "p"
    x = load_simulate_config(None, {"random_views": 1, "report_samples": 0})
    assert simulate_dataset(tmp_path / "r", pairs, x, False).ok
    first = tree_bytes(pairs, ("timings", "seconds"))
    since = max(p.stat().st_mtime for p in pairs.rglob("*") if p.is_file())
    # another splat radius, and a slow cloud report so that the kill lands between the pairs and the marker
    y = _start(_cli("simulate", tmp_path / "r", pairs, "--random-views", "1", "--splat-radius-scale", "2",
                    "--report-samples", "5000000", "--quiet"))
    _kill_once_rewriting(y, pairs / "tshirt", since)
    assert not (pairs / "tshirt/meta.json").exists(), "the killed run left a marker over the pairs it rewrote"
    s = simulate_dataset(tmp_path / "r", pairs, x, False)
    assert s.ok and s.done == ["tshirt"], s.text()
    _same_tree(tree_bytes(pairs, ("timings", "seconds")), first)
    for bad in (tmp_path / "r", tmp_path / "r" / "pairs"):
        r = subprocess.run(_cli("simulate", tmp_path / "r", bad, "--quiet"), cwd=ROOT, capture_output=True, text=True)
        assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert str(bad) in r.stderr and not (tmp_path / "r" / "pairs").exists()
        print(f"[kill] {r.stderr.strip()}")
    print("[kill] simulate X, Y killed mid-asset, X: re-simulated, same bytes")


def test_eval_killed_under_other_settings_leaves_no_stale_marker(garment, tmp_path):
    """The same for `gceval run`: X, then other albedo samples killed once it rewrites the asset's results, then
    X: evaluated again, the same files as the first X run (no metrics of one run beside renders of the other)."""
    from gceval.config import load_eval_config
    from gceval.run import run_eval

    keys = {"method": "mirror", "assets": str(garment / "assets"), "out": str(tmp_path / "e"), "name": "m",
            "protocol.resolution": 32, "protocol.spp": 2, "protocol.chamfer_samples": 2000}
    x = load_eval_config(None, keys)
    s, _ = run_eval(x, show_progress=False)
    assert s.ok and s.done == ["tshirt"], s.text()
    run = tmp_path / "e" / "m"
    first = tree_bytes(run, skip=("summary.json", "metrics.json", "sheet.png"))
    metrics = json.loads((run / "tshirt/metrics.json").read_text())
    since = max(p.stat().st_mtime for p in run.rglob("*") if p.is_file())
    y = _start([sys.executable, "-m", "gceval.cli", "run", "--method", "mirror", "--assets", garment / "assets",
                "--out", tmp_path / "e", "--name", "m", "--resolution", "32", "--spp", "2", "--albedo-samples", "8",
                "--chamfer-samples", "6000000", "--quiet"])
    _kill_once_rewriting(y, run / "tshirt", since)
    assert not (run / "tshirt/metrics.json").exists(), "the killed run left a marker over the files it rewrote"
    s, _ = run_eval(x, show_progress=False)
    assert s.ok and s.done == ["tshirt"], s.text()
    _same_tree(tree_bytes(run, skip=("summary.json", "metrics.json", "sheet.png")), first)
    again = json.loads((run / "tshirt/metrics.json").read_text())
    assert {k: again[k] for k in ("reconstruction", "nvs")} == {k: metrics[k] for k in ("reconstruction", "nvs")}
    print("[kill] gceval run X, Y killed mid-asset, X: evaluated again, same files and metrics")


def test_output_lock_between_two_processes(tmp_path):
    """The lock itself, between two plain processes: the second is refused naming the first (pid, host, command,
    start); once the first is killed, the next holder takes over with a warning and removes the file on release."""
    code = ("import sys, time; from gcdata.locking import output_lock\n"
            "with output_lock(sys.argv[1], 'holder-command'):\n    print('held', flush=True); time.sleep(60)\n")
    a = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert a.stdout.readline().strip() == "held"
        from gcdata.locking import LOCK_FILE, LockedError, output_lock

        with pytest.raises(LockedError, match=rf"pid {a.pid} on .*`holder-command`, started 20") as e:
            with output_lock(tmp_path):
                pass
        print(f"[kill] lock refused: {e.value}")
    finally:
        a.kill()
        a.wait()
    probe = ("import sys; from gcdata.locking import output_lock\n"
             "with output_lock(sys.argv[1]):\n    print('taken')\n")
    b = subprocess.run([sys.executable, "-c", probe, str(tmp_path)], cwd=ROOT, capture_output=True, text=True)
    assert b.stdout.strip() == "taken" and f"taking over the output lock of pid {a.pid}" in b.stderr, b.stderr
    assert "no longer running" in b.stderr and not (tmp_path / LOCK_FILE).exists()
    print(f"[kill] dead holder: {b.stderr.strip()}")
