"""The Ray engine (`--engine ray`) on a local Ray instance: the same bytes as the local engine for render, simulate
and eval, and a worker killed mid-run loses and duplicates nothing."""
import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray", reason="ray is not installed (pip install '.[ray]')")

SMALL = {"resolution": 48, "spp": 2, "random_views": 1}


@pytest.fixture(scope="module")
def local_ray():
    # two logical GPUs (this machine has none): Ray's GPU scheduling runs as on a GPU node
    ray.init(num_cpus=2, num_gpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def samples(tmp_path_factory):
    from gcdata.samples import write_samples

    root = tmp_path_factory.mktemp("ray_samples")
    write_samples(root)
    return root


def _files(root: Path) -> dict:
    """Every output file's bytes, but the JSON that records timings or the run's folder, and the dataset card (it
    names the dataset's folder)."""
    return {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name not in ("meta.json", "index.json", "summary.json", "metrics.json", "README.md")}


@pytest.mark.slow  # make test-slow (CI): keeps make test under 10 minutes
def test_ray_and_local_engines_give_the_same_bytes(local_ray, samples, tmp_path):
    from gcdata.render import load_render_config, render_dataset
    from gcdata.simulate import load_simulate_config, simulate_dataset

    out = {}
    for engine in ("local", "ray"):
        cfg = load_render_config(None, {**SMALL, "engine": engine, "workers": 2})
        s = render_dataset([samples], tmp_path / engine / "render", cfg, show_progress=False)
        assert s.ok and len(s.done) == 4, s.text()
        sim = simulate_dataset(tmp_path / engine / "render", tmp_path / engine / "pairs",
                               load_simulate_config(None, {"engine": engine, "workers": 2, "report_samples": 2000,
                                                                "random_views": 1}),
                               show_progress=False)
        assert sim.ok, sim.text()
        out[engine] = (_files(tmp_path / engine / "render"), _files(tmp_path / engine / "pairs"))
        if engine == "ray":
            assert s.engine["engine"] == "ray" and s.engine["cpus"] == 2
    for a, b in zip(out["local"], out["ray"]):
        assert a.keys() == b.keys() and len(a) > 50
        assert [k for k in a if a[k] != b[k]] == []
    # a second run skips everything, under either engine
    s = render_dataset([samples], tmp_path / "ray" / "render", load_render_config(None, {**SMALL, "engine": "ray"}),
                       show_progress=False)
    assert s.ok and not s.done and len(s.skipped) == 4


@pytest.mark.slow  # make test-slow (CI): keeps make test under 10 minutes
def test_gceval_run_on_ray_scores_as_locally(local_ray, tmp_path):
    from gceval.cli import main

    scores = {}
    for engine in ("local", "ray"):
        out = tmp_path / engine
        assert main(["run", "--method", "mirror", "--resolution", "48", "--spp", "2", "--out", str(out), "--quiet",
                     "--engine", engine, "--workers", "2"]) == 0
        s = json.loads((out / "mirror" / "summary.json").read_text())
        scores[engine] = {a: (m["reconstruction"]["psnr"], m["reconstruction"]["chamfer"]) for a, m in s["assets"].items()}
    assert scores["local"] == scores["ray"] and len(scores["ray"]) == 4


def _task_processes() -> list[int]:
    """PIDs of Ray workers executing a gcdata task right now (Ray titles them after the task function)."""
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if b"ray::_run_one" in (d / "cmdline").read_bytes():
                    pids.append(int(d.name))
            except OSError:
                pass
    return pids


def _render_killing_one_worker(samples, out, cfg):
    """Render in a thread while SIGKILLing the first Ray task process seen; (summary, killed pid or None)."""
    from gcdata.render import render_dataset

    result = {}
    t = threading.Thread(target=lambda: result.update(s=render_dataset([samples], out, cfg, show_progress=False)))
    t.start()
    killed = None
    deadline = time.monotonic() + 120
    while killed is None and t.is_alive() and time.monotonic() < deadline:
        pids = _task_processes()
        if pids:
            time.sleep(0.3)  # let it get into the asset
            try:
                os.kill(pids[0], signal.SIGKILL)
                killed = pids[0]
            except ProcessLookupError:
                pass
        time.sleep(0.05)
    t.join(timeout=300)
    return result["s"], killed


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds the worker through /proc")
def test_without_retries_the_asset_of_a_dead_worker_fails_alone_and_a_rerun_completes_it(local_ray, samples,
                                                                                         tmp_path):
    from gcdata.render import load_render_config, render_dataset

    over = {"resolution": 160, "spp": 8, "random_views": 1, "engine": "ray", "workers": 2}
    s, killed = _render_killing_one_worker(samples, tmp_path / "ray", load_render_config(None, {**over, "retries": 0}))
    assert killed is not None, "no Ray task process seen to kill"
    assert len(s.failed) == 1 and len(s.done) == 3, s.text()
    assert "Ray worker died" in next(iter(s.failed.values()))
    again = render_dataset([samples], tmp_path / "ray", load_render_config(None, over), show_progress=False)
    assert again.ok and again.done == list(s.failed) and sorted(again.skipped) == sorted(s.done), again.text()


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds the worker through /proc")
def test_a_killed_worker_is_retried_and_nothing_is_lost_or_duplicated(local_ray, samples, tmp_path):
    from gcdata.layout import read_json
    from gcdata.render import load_render_config, render_dataset

    over = {"resolution": 160, "spp": 8, "random_views": 1}
    ref = render_dataset([samples], tmp_path / "ref", load_render_config(None, over), show_progress=False)
    assert ref.ok
    cfg = load_render_config(None, {**over, "engine": "ray", "workers": 2, "retries": 2})
    s, killed = _render_killing_one_worker(samples, tmp_path / "ray", cfg)
    assert killed is not None, "no Ray task process seen to kill"
    assert s.ok and sorted(s.done) == sorted(ref.done), s.text()  # the killed asset ran again elsewhere
    index = read_json(tmp_path / "ray" / "index.json")["assets"]
    assert sorted(index) == sorted(ref.done) and all(e["status"] == "complete" for e in index.values())
    a, b = _files(tmp_path / "ref"), _files(tmp_path / "ray")
    assert a.keys() == b.keys() and [k for k in a if a[k] != b[k]] == []  # no torn or duplicated file
    assert not [p for p in (tmp_path / "ray").rglob("*") if ".tmp" in p.name]  # no temporary left behind


def test_ray_gives_each_gpu_task_its_own_gpu(local_ray, tmp_path):
    """A task that needs a GPU (a CUDA variant) asks one (num_gpus); Ray sets each worker's CUDA_VISIBLE_DEVICES to
    the one it was given: two tasks at a time, never the same GPU at once."""
    import sys

    import test_devices
    from gcdata.engine import EngineOptions, Job, run_batch

    ray.cloudpickle.register_pickle_by_value(sys.modules["test_devices"])  # the workers do not import tests/
    jobs = [Job(f"g{i}", f"in/g{i}.obj") for i in range(4)]
    s = run_batch(jobs, test_devices.DeviceTask(gpu=True, sleep=0.5), EngineOptions(engine="ray", workers=2), tmp_path,
                  False)
    assert s.ok, s.text()
    res = list(s.results.values())
    assert {r["device"] for r in res} == {"0", "1"}
    assert all(a["device"] != b["device"] for a, b in test_devices._overlapping(res))
    assert s.engine["gpus"] == 2 and s.engine["gpu_per_task"] and s.engine["tasks_in_flight"] == 2
