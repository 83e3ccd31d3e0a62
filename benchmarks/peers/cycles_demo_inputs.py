"""Inputs for the Cycles peer's demo: a normalised copy of a garment and a cams.json (project venv: trimesh).

    python benchmarks/peers/cycles_demo_inputs.py GARMENT.obj OUTDIR [--size 512] [--fov 40] [--distance 2]

Writes OUTDIR/garment.obj (+ .mtl + texture; bounding box centred at the origin, largest extent 1, +Y up as in
the source) and OUTDIR/cams.json with views az000 (camera on +Z looking at the origin) and az090 (camera on +X).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from gcdata.camera import Camera, Intrinsics, orbit_position  # noqa: E402


def look_at_opencv(eye, target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """OpenCV camera-to-world (x right, y down, z forward) at ``eye`` looking at ``target``.

    Written out here on purpose: ``gcdata.camera.look_at`` (at the commit this branch started from) returns
    x = z cross (-up), which is *left*, so its cameras are rotated 180 degrees about the optical axis (world +Y
    projects below the image centre). This one follows the brief: from (0,0,2), x=(1,0,0), y=(0,-1,0), z=(0,0,-1).
    """
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)  # forward x up = right
    x /= np.linalg.norm(x)
    y = np.cross(z, x)  # = down
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, eye
    return m


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("garment")
    p.add_argument("outdir")
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--fov", type=float, default=40.0)
    p.add_argument("--distance", type=float, default=2.0)
    p.add_argument("--azimuths", default="0,90")
    a = p.parse_args()
    out = Path(a.outdir)
    out.mkdir(parents=True, exist_ok=True)

    mesh = trimesh.load(a.garment, force="mesh", process=False)
    lo, hi = mesh.bounds
    mesh.apply_translation(-(lo + hi) / 2.0)
    mesh.apply_scale(1.0 / float(np.max(hi - lo)))
    mesh.export(out / "garment.obj", mtl_name="garment.mtl")
    print("normalised bounds", mesh.bounds.tolist(), "vertices", len(mesh.vertices), "faces", len(mesh.faces))

    k = Intrinsics.from_fov(a.fov, a.size, a.size)
    views = []
    for az in (float(s) for s in a.azimuths.split(",")):
        cam = Camera(k, look_at_opencv(orbit_position(az, 0.0, a.distance)))
        views.append({"name": f"az{int(round(az)):03d}", "c2w_opencv": cam.c2w.tolist(), "fov_x_deg": a.fov,
                      "width": a.size, "height": a.size})
    (out / "cams.json").write_text(json.dumps({"views": views}, indent=2))
    print("wrote", out / "garment.obj", out / "cams.json")


if __name__ == "__main__":
    main()
