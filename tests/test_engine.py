"""The batch engine on a toy task (no Mitsuba): workers live across jobs and are recycled, every failure stays with
its job (an exception, a dead worker), finished jobs are skipped by their marker, workers die with the driver."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from conftest import children
from gcdata.engine import EngineOptions, Job, Task, run_batch
from gcdata.errors import AssetError


class ToyTask(Task):
    """Writes OUT/KEY.done with the worker's pid; job args say how to misbehave."""

    verb = "toyed"

    def __init__(self, out: Path, sleep: float = 0.0):
        self.out, self.sleep = Path(out), sleep

    def units(self, job):
        return 2

    def completed(self, job):
        p = self.out / f"{job.key}.done"
        return {"pid": int(p.read_text())} if p.is_file() else None

    def run(self, job, progress):
        kind = job.args[0] if job.args else "ok"
        time.sleep(self.sleep)
        progress(1)
        if kind == "user-error":
            raise AssetError(f"{job.label}: not a garment")
        if kind == "bug":
            raise KeyError("no such thing")
        if kind == "die":
            os.kill(os.getpid(), signal.SIGKILL)
        progress(1)
        (self.out / f"{job.key}.done").write_text(str(os.getpid()))
        return {"pid": os.getpid(), "warnings": ["a warning"] if kind == "warn" else []}


def test_workers_live_across_jobs_and_are_recycled(tmp_path):
    jobs = [Job(f"a{i}", f"in/a{i}.obj") for i in range(8)]
    s = run_batch(jobs, ToyTask(tmp_path, 0.05), EngineOptions(workers=2, worker_max_jobs=3), tmp_path, False)
    assert s.ok and sorted(s.done) == sorted(j.key for j in jobs), s.text()
    pids = [r["pid"] for r in s.results.values()]
    per_pid = {p: pids.count(p) for p in set(pids)}
    assert os.getpid() not in per_pid
    assert max(per_pid.values()) > 1, per_pid  # a worker took several jobs (not one process per job)
    assert max(per_pid.values()) <= 3 and len(per_pid) >= 3, per_pid  # and was replaced after three


def test_failures_stay_with_their_jobs(tmp_path, capsys):
    kinds = ["ok", "user-error", "ok", "bug", "die", "warn", "ok"]
    jobs = [Job(f"j{i}", f"in/j{i}.obj", (k,)) for i, k in enumerate(kinds)]
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        out.mkdir()
        run_jobs = jobs if workers == 2 else [j for j in jobs if j.args[0] != "die"]  # 'die' would kill pytest
        s = run_batch(run_jobs, ToyTask(out), EngineOptions(workers=workers), out, False)
        assert s.failed["j1"] == "in/j1.obj: not a garment"  # a user error, as it is
        assert s.failed["j3"].startswith("in/j3.obj: KeyError")  # a bug, named with its job
        if workers == 2:
            assert "worker process died" in s.failed["j4"] and "in/j4.obj" in s.failed["j4"]
        assert sorted(s.done) == ["j0", "j2", "j5", "j6"], s.text()
        assert s.warnings == {"j5": ["a warning"]} and "WARNING j5: a warning" in s.text()
        # a re-run skips what is done and retries what failed
        s2 = run_batch(run_jobs, ToyTask(out), EngineOptions(workers=workers), out, False)
        assert sorted(s2.skipped) == ["j0", "j2", "j5", "j6"] and not s2.done
    assert "KeyError" in capsys.readouterr().err  # the bug's traceback is shown, once per run


DRIVER = """
import sys, time
sys.path.insert(0, {tests!r})
from pathlib import Path
from test_engine import ToyTask
from gcdata.engine import EngineOptions, Job, run_batch
run_batch([Job(f"x{{i}}", "x") for i in range(50)], ToyTask(Path({out!r}), 2.0), EngineOptions(workers=2), Path({out!r}), False)
"""


def test_workers_die_with_the_driver(tmp_path):
    if not sys.platform.startswith("linux"):
        import pytest

        pytest.skip("checked through /proc")
    code = DRIVER.format(tests=str(Path(__file__).parent), out=str(tmp_path))
    proc = subprocess.Popen([sys.executable, "-c", code])
    deadline = time.time() + 60
    workers = []
    while time.time() < deadline and len(workers) < 2:
        workers = [k for k in children(proc.pid) if "spawn_main" in open(f"/proc/{k}/cmdline").read()]
        time.sleep(0.1)
    assert len(workers) == 2, "workers did not start"
    proc.kill()
    proc.wait()
    deadline = time.time() + 5
    alive = workers
    while alive and time.time() < deadline:
        alive = [w for w in alive if os.path.exists(f"/proc/{w}") and "Z" not in open(f"/proc/{w}/stat").read().split()[2]]
        time.sleep(0.1)
    assert not alive, f"workers {alive} outlived the driver"


def test_progress_off_a_terminal_is_plain_lines(tmp_path, capsys):
    """stderr not a terminal (a log, a pipe, CI): no carriage returns or escape sequences, plain lines instead;
    on a terminal the tqdm bars."""
    import io

    from gcdata.engine.progress import Progress

    jobs = [Job(f"a{i}", f"in/a{i}.obj", ("warn" if i == 1 else "ok",)) for i in range(3)]
    s = run_batch(jobs, ToyTask(tmp_path), EngineOptions(workers=1), tmp_path, show_progress=True)
    assert s.ok
    err = capsys.readouterr().err
    assert "\r" not in err and "\x1b" not in err, repr(err)
    assert err.splitlines()[-1].startswith("assets 3/3, units 6/6, ") and "warning: a warning" in err
    log = io.StringIO()
    p = Progress(4, 1, 10, stream=log, interval_s=0.0)
    p.units_done(4)
    p.job_done()
    p.write("FAILED x: y")
    p.close()
    assert log.getvalue().splitlines() == ["assets 1/4, units 4/10, 0 s", "assets 2/4, units 4/10, 0 s",
                                           "FAILED x: y", "assets 2/4, units 4/10, 0 s"]

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    term = Terminal()
    p = Progress(2, 0, 4, stream=term)
    p.units_done(2)
    p.close()
    assert "\r" in term.getvalue() and "units" in term.getvalue()  # tqdm's bars
    quiet = io.StringIO()
    p = Progress(2, 0, 4, enabled=False, stream=quiet, interval_s=0.0)
    p.units_done(2)
    p.write("warning: w")
    p.close()
    assert quiet.getvalue() == "warning: w\n"


def test_engine_knows_nothing_of_the_renderer():
    """gcdata.engine never imports gcdata.render (backend set-up is each task's setup_worker), and a toy batch in
    worker processes does not load Mitsuba or Dr.Jit."""
    import ast

    for path in sorted((Path(__file__).resolve().parents[1] / "gcdata" / "engine").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                name = ("." * node.level) + (node.module or "")
                assert not (name.startswith("..render") or name.startswith("gcdata.render")), f"{path.name}: {name}"
            elif isinstance(node, ast.Import):
                assert not any(a.name.startswith(("gcdata.render", "mitsuba", "drjit")) for a in node.names), path.name


def test_workers_0_is_one_per_core_at_most_one_per_job(tmp_path):
    from gcdata.engine import local_workers

    cores = os.cpu_count() or 1
    assert local_workers(0, 100) == cores and local_workers(0, 1) == 1 and local_workers(3, 2) == 2
    EngineOptions(workers=0).validate()  # allowed with the local engine
    jobs = [Job(f"w{i}", f"in/w{i}.obj") for i in range(4)]
    s = run_batch(jobs, ToyTask(tmp_path, 0.05), EngineOptions(workers=0), tmp_path, False)
    assert s.ok and sorted(s.done) == sorted(j.key for j in jobs), s.text()
    pids = {r["pid"] for r in s.results.values()}
    assert (os.getpid() in pids) == (cores == 1) and len(pids) <= cores, pids
