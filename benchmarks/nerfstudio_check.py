"""A gcdata render folder read by nerfstudio itself: its ``NerfstudioDataParser`` and depth loader, run in their own
venv (benchmarks/peers/setup_nerfstudio.sh; nerfstudio is never a toolkit dependency), against the toolkit's readers
of the same folder: every frame found, the poses and intrinsics, and the depth nerfstudio loads against the EXR
z-depth (normalised units) on garment pixels, 0 on the background.

    .venv/bin/python benchmarks/nerfstudio_check.py [RENDER/ASSET ...]
      (default: one embedded sample rendered here at 256 px; env NS_PY: the nerfstudio venv's python)

Prints the largest differences and exits non-zero when one is beyond float32 precision.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
NS_PY = Path(os.environ.get("NS_PY", ROOT / "benchmarks" / ".venv-nerfstudio" / "bin" / "python"))


def check(folder: Path, work: Path) -> dict:
    from gcdata.camera import OPENCV_TO_OPENGL
    from gcdata.layout.render import AssetDir

    npz = work / f"{folder.name}.npz"
    subprocess.run([str(NS_PY), str(ROOT / "benchmarks" / "peers" / "nerfstudio_load.py"), str(folder), str(npz)],
                   check=True)
    ns = np.load(npz)
    adir = AssetDir(folder)
    views = {v.name: v for v in adir.views()}
    names = [str(n) for n in ns["names"]]
    assert sorted(names) == sorted(views), (sorted(names), sorted(views))
    rel, absolute, pose, intr, bg = 0.0, 0.0, 0.0, 0.0, 0.0
    for i, name in enumerate(names):
        v = views[name]
        z = adir.read_depth(v.files).astype(np.float64)
        m = adir.read_mask(v.files)
        mask = m if m.dtype == bool else m > 0.5
        d = ns["depth"][i].astype(np.float64)
        absolute = max(absolute, float(np.abs(d[mask] - z[mask]).max()))
        rel = max(rel, float((np.abs(d[mask] - z[mask]) / z[mask]).max()))
        bg = max(bg, float(np.abs(d[~mask]).max()) if (~mask).any() else 0.0)
        gl = v.camera.c2w @ OPENCV_TO_OPENGL  # transforms.json (and nerfstudio) hold OpenGL camera-to-world
        pose = max(pose, float(np.abs(ns["c2w"][i] - gl[:3]).max()))
        k = v.camera.intrinsics
        intr = max(intr, float(np.abs([ns["fx"][i] - k.fx, ns["fy"][i] - k.fy, ns["cx"][i] - k.cx,
                                       ns["cy"][i] - k.cy]).max()))
    return {"frames": len(names), "depth_rel": rel, "depth_abs": absolute, "background": bg, "pose": pose,
            "intrinsics": intr, "depth_unit_scale_factor": float(ns["depth_unit_scale_factor"])}


def main(argv: list[str]) -> int:
    if not NS_PY.exists():
        print(f"{NS_PY}: no nerfstudio venv; make one with benchmarks/peers/setup_nerfstudio.sh", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        folders = [Path(a) for a in argv]
        if not folders:
            from gcdata.render import load_render_config, render_dataset
            from gcdata.samples import write_samples

            write_samples(work / "assets", names=["tshirt"])
            render_dataset([work / "assets"], work / "render", load_render_config(None, {"resolution": 256, "spp": 4}),
                           show_progress=False)
            folders = [work / "render" / "tshirt"]
        bad = 0
        for f in folders:
            r = check(f, work)
            ok = r["depth_rel"] < 1e-6 and r["background"] == 0 and r["pose"] < 1e-6 and r["intrinsics"] < 1e-3
            bad += not ok
            print(f"{f}: {r['frames']} frames; depth nerfstudio loads vs the EXR z-depth: max relative "
                  f"{r['depth_rel']:.2e}, max absolute {r['depth_abs']:.2e} (normalised units), background "
                  f"{r['background']:g}; poses {r['pose']:.1e}; intrinsics {r['intrinsics']:.1e} px; "
                  f"depth_unit_scale_factor {r['depth_unit_scale_factor']:g} -> {'OK' if ok else 'MISMATCH'}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
