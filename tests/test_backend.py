"""Mitsuba/Dr.Jit set-up in one place (gcdata.render.variant.setup_backend): every task's setup_worker adopts the
driver's state the same way (kernel cache, variant, threads) without probing again, and a SceneRenderer refuses to
run in a process where nobody set it up."""
import subprocess
import sys

from conftest import ROOT

_WORKER = r"""
import sys
from pathlib import Path
import gcdata.render.variant as v

def no_probe(*a, **k):
    raise AssertionError("a worker probed the variant again")

state = eval(sys.argv[1])
v._probe = v.choose_variant = no_probe  # a worker adopts the driver's variant
kind = sys.argv[2]
if kind == "render":
    from gcdata.render import RenderTask, load_render_config
    RenderTask(Path("o"), load_render_config(None, {}), state).setup_worker(3)
elif kind == "eval":
    from gceval.config import EvalConfig
    from gceval.run import EvalTask
    EvalTask(EvalConfig(), Path("gt"), None, state).setup_worker(3)
else:
    from gcdata.simulate import SimulateTask, load_simulate_config
    SimulateTask(Path("p"), load_simulate_config(None, {"task": "edit"}), state).setup_worker(3)
import drjit as dr, mitsuba as mi
print(mi.variant(), v._kernel_cache, dr.thread_count())
"""


def test_every_task_sets_up_a_worker_the_same_way(tmp_path):
    from gcdata.render.variant import setup_backend

    cache = tmp_path / "kernels"
    code = ("import sys; from gcdata.render.variant import setup_backend; "
            "print(repr(setup_backend(kernel_cache=sys.argv[1])))")
    r = subprocess.run([sys.executable, "-c", code, str(cache)], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    state = r.stdout.strip().splitlines()[-1]
    assert str(cache) in state
    outs = set()
    for kind in ("render", "eval", "simulate"):
        r = subprocess.run([sys.executable, "-c", _WORKER, state, kind], capture_output=True, text=True, cwd=ROOT,
                           env={k: val for k, val in __import__("os").environ.items() if k != "GCDATA_KERNEL_CACHE"})
        assert r.returncode == 0, f"{kind}: {r.stderr}"
        outs.add(r.stdout.strip().splitlines()[-1])
    assert len(outs) == 1, outs
    variant, folder, threads = outs.pop().split()
    assert variant == eval(state)["variant"] and folder == str(cache) and threads == "3"
    assert setup_backend()["variant"]  # and in this process, the driver's way


def test_scene_renderer_refuses_without_setup():
    code = ("import mitsuba as mi; mi.set_variant('scalar_rgb')\n"
            "from gcdata.asset import GarmentAsset\nfrom gcdata.samples import build_garment\n"
            "from gcdata.render.scene import SceneRenderer\n"
            "from gcdata.errors import ConfigError\n"
            "asset = GarmentAsset('skirt', None, 'obj', build_garment('skirt').mesh_parts())\n"
            "try:\n    SceneRenderer(asset)\nexcept ConfigError as e:\n    print('REFUSED', e)\n"
            "from gcdata.render.variant import setup_backend\nsetup_backend()\nSceneRenderer(asset)\nprint('BUILT')\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert "REFUSED Mitsuba is not set up in this process" in r.stdout and "setup_backend" in r.stdout
    assert r.stdout.strip().endswith("BUILT")  # once set up, the same scene builds
