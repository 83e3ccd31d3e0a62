"""The RGB pass's sampler (recorded, counts rounded as Mitsuba does), files written behind the next render, and the
kernel cache folder."""
import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT

from gcdata.errors import ConfigError, OutputError


@pytest.fixture(scope="module")
def tshirt(tmp_path_factory):
    from gcdata.samples import write_samples

    return write_samples(tmp_path_factory.mktemp("samples"), names=["tshirt"])[0]


def _render(src, out, **over):
    from gcdata.render import load_render_config, render_dataset

    cfg = load_render_config(None, {"resolution": 32, "trajectories": ["zigzag"], "zigzag_step_deg": 180.0, **over})
    s = render_dataset([src], out, cfg, show_progress=False)
    assert s.ok, s.text()
    return json.loads((out / "tshirt" / "meta.json").read_text())


def test_sampler_and_rendered_count_are_recorded(tshirt, tmp_path):
    meta = _render(tshirt, tmp_path / "mj", spp=32)
    assert meta["settings"]["sampler"] == "multijitter"
    assert meta["sampling"] == {"sampler": "multijitter", "spp_requested": 32, "spp": 35, "pixel_filter": "box"}
    meta = _render(tshirt, tmp_path / "st", spp=8, sampler="stratified")
    assert meta["sampling"]["spp"] == 9 and meta["sampling"]["spp_requested"] == 8
    meta = _render(tshirt, tmp_path / "ind", spp=7, sampler="independent")
    assert meta["sampling"]["spp"] == 7


def test_unknown_sampler_is_a_config_error_naming_the_key(tshirt, tmp_path):
    r = subprocess.run([sys.executable, "-m", "gcdata.cli", "render", str(tshirt), str(tmp_path / "o"), "--sampler",
                        "sobol"], capture_output=True, text=True, cwd=ROOT)
    # the flag lists the choices (argparse refuses the value, naming the flag and every valid sampler)
    assert r.returncode == 2 and "--sampler" in r.stderr and "invalid choice: 'sobol'" in r.stderr \
        and "multijitter" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_multijitter_is_cleaner_than_independent_at_equal_spp(tshirt):
    """The reason for the default: at 16 spp, multijitter's error against its own 1024-spp image is well below the
    independent sampler's (each renderer's own reference, different seeds)."""
    from gcdata.camera import Intrinsics, orbit_camera
    from gcdata.exchange import load_asset
    from gcdata.imageio import linear_to_srgb
    from gcdata.normalize import normalization_matrix
    from gcdata.render.scene import RenderSettings, SceneRenderer
    from gcdata.render.variant import choose_variant

    choose_variant()
    a = load_asset(tshirt)
    a = a.transformed(normalization_matrix(a)[0])
    cam = orbit_camera(Intrinsics.from_fov(40.0, 128), 30.0, 20.0, 2.0)

    def srgb(x):
        return linear_to_srgb(np.clip(x[..., :3] + 1.0 - x[..., 3:4], 0, 1))

    psnr = {}
    for sampler in ("independent", "multijitter"):
        r = SceneRenderer(a, RenderSettings(spp=16, sampler=sampler))
        ref = srgb(r.render_rgba(cam, seed=99, spp=1024))
        err = np.mean([np.mean((srgb(r.render_rgba(cam, seed=s)) - ref) ** 2) for s in (1, 2)])
        psnr[sampler] = 10 * np.log10(1.0 / err)
    print(psnr)
    assert psnr["multijitter"] > psnr["independent"] + 2.0, psnr


def test_write_behind_raises_a_failed_write():
    from gcdata.imageio import WriteBehind

    done = []

    def fail():
        raise OutputError("x.png: cannot write (No space left on device)")

    w = WriteBehind()
    w.submit(done.append, 1)
    w.submit(fail)
    with pytest.raises(OutputError, match="No space"):
        w.submit(done.append, 2)  # the previous write's error surfaces here
    w.submit(fail)
    with pytest.raises(OutputError):
        w.close()
    assert done == [1]


def test_write_behind_with_two_in_flight_runs_them_at_once_and_raises_each_error():
    """Two writes in flight run on two threads at once (the second starts while the first is still running); a third
    waits for the oldest; a failed write is raised by a later submit or by close, after the rest are done."""
    import threading

    from gcdata.imageio import WriteBehind

    first_running, release, done = threading.Event(), threading.Event(), []

    def slow():
        first_running.set()
        assert release.wait(10)
        done.append("slow")

    def fail():
        raise OutputError("y.exr: cannot write (No space left on device)")

    w = WriteBehind(2)
    w.submit(slow)
    assert first_running.wait(10)
    w.submit(done.append, "fast").result(timeout=10)  # ran while the first was still running
    assert done == ["fast"]
    release.set()
    w.submit(fail)
    w.submit(done.append, "after")  # waited for the oldest in flight, whatever became of the failed one
    with pytest.raises(OutputError, match="No space"):
        w.close()
    assert done == ["fast", "slow", "after"]


def test_kernel_cache_folder_is_used_and_cannot_move_after_import(tshirt, tmp_path):
    cache = tmp_path / "kernels"
    r = subprocess.run([sys.executable, "-m", "gcdata.cli", "render", str(tshirt), str(tmp_path / "o"), "--quiet",
                        "--resolution", "32", "--spp", "2", "--kernel-cache", str(cache)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert len(list((cache / ".drjit").iterdir())) > 0, "no kernel written to the chosen folder"
    import drjit  # noqa: F401 -- this process's Dr.Jit already looks in the default place

    from gcdata.render.variant import use_kernel_cache

    with pytest.raises(ConfigError, match="kernel_cache"):
        use_kernel_cache(tmp_path / "elsewhere")
