"""GPUs on many workers, the scheduling logic on CPU (no GPU here): ``--devices 0,1`` pins one local worker per
device through CUDA_VISIBLE_DEVICES, replacements take the device they free; on Ray a CUDA variant asks one GPU per
task (``num_gpus``) and a cluster without GPUs is refused instead of waiting forever (tests/test_ray.py runs GPU tasks on
a local Ray instance with two logical GPUs: each gets its own)."""
from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from gcdata.engine import EngineOptions, Job, Task, parse_devices, run_batch


class DeviceTask(Task):
    """Records the device a job saw, its process and when it ran."""

    verb = "seen"

    def __init__(self, gpu: bool = False, sleep: float = 0.0):
        self.gpu, self.sleep = gpu, sleep

    def uses_gpu(self) -> bool:
        return self.gpu

    def run(self, job, progress):
        t0 = time.time()
        time.sleep(self.sleep)
        return {"device": os.environ.get("CUDA_VISIBLE_DEVICES"), "pid": os.getpid(), "t0": t0, "t1": time.time()}


def _overlapping(results: list[dict]) -> list[tuple[dict, dict]]:
    return [(a, b) for i, a in enumerate(results) for b in results[i + 1:] if a["t0"] < b["t1"] and b["t0"] < a["t1"]]


def test_local_devices_pin_one_worker_per_device(tmp_path):
    jobs = [Job(f"a{i}", f"in/a{i}.obj") for i in range(5)]
    before = os.environ.get("CUDA_VISIBLE_DEVICES")
    s = run_batch(jobs, DeviceTask(sleep=0.2), EngineOptions(devices="3,GPU-5", worker_max_jobs=2), tmp_path, False)
    assert s.ok and len(s.done) == 5, s.text()
    assert os.environ.get("CUDA_VISIBLE_DEVICES") == before  # the driver's own environment is left as it was
    res = list(s.results.values())
    assert {r["device"] for r in res} == {"3", "GPU-5"}
    per_pid = {}
    for r in res:
        per_pid.setdefault(r["pid"], set()).add(r["device"])
    assert all(len(d) == 1 for d in per_pid.values()) and len(per_pid) >= 3  # recycled workers kept one device each
    assert all(a["device"] != b["device"] for a, b in _overlapping(res))  # never two jobs at once on one device
    assert s.engine == {"engine": "local", "devices": ["3", "GPU-5"]}


def test_ray_task_options_ask_one_gpu_per_cuda_task():
    from gcdata.engine.ray import task_options, tasks_in_flight
    from gcdata.errors import ConfigError

    assert task_options(DeviceTask(gpu=True), 4, 20, 2)["num_gpus"] == 1
    assert task_options(DeviceTask(gpu=False), 4, 20, 2)["num_gpus"] == 0
    with pytest.raises(ConfigError, match="needs GPUs"):
        tasks_in_flight(0, {"CPU": 64}, 4, gpu=True)
    assert tasks_in_flight(0, {"CPU": 64, "GPU": 8}, 4, gpu=True) == 8
    assert tasks_in_flight(0, {"CPU": 64, "GPU": 8}, 4, gpu=False) == 16
    assert tasks_in_flight(3, {"CPU": 64, "GPU": 8}, 4, gpu=True) == 3


def test_devices_key_is_checked():
    assert parse_devices("0, 1") == ["0", "1"] and parse_devices(None) == []
    for bad in ("0,0", "0,,1"):
        with pytest.raises(ValueError, match="devices"):
            parse_devices(bad)
    from gcdata.errors import ConfigError
    from gcdata.render import load_render_config

    with pytest.raises(ConfigError, match="devices"):
        load_render_config(None, {"devices": "1,1"})


def test_render_task_asks_a_gpu_for_a_cuda_variant(tmp_path):
    from gcdata.render import load_render_config
    from gcdata.render.job import RenderTask

    assert RenderTask(Path(tmp_path), load_render_config(None, {"variant": "cuda_ad_rgb"})).uses_gpu()
    assert not RenderTask(Path(tmp_path), load_render_config(None, {"variant": "llvm_ad_rgb"})).uses_gpu()
    assert RenderTask(Path(tmp_path), load_render_config(None, {}), {"variant": "cuda_ad_rgb"}).uses_gpu()
