"""A method run by ``gceval run --method command`` in its own environment: here the toolkit's ``mirror`` floor,
called through the public API, so that it scores exactly as ``--method mirror`` does (tests/test_command.py runs it
with another venv's Python). A model with its own dependencies follows the same shape: read ``INPUT/input.png`` and
``INPUT/camera.json``, write the ``precomputed`` layout into ``OUTPUT``.

    python examples/mirror_command.py INPUT OUTPUT
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def main(inp_dir: str, out_dir: str) -> int:
    from gcdata.camera import Camera
    from gcdata.exchange.ply import write_colored_mesh, write_point_cloud
    from gcdata.imageio import read_png
    from gceval.methods import MethodInput
    from gceval.methods.mirror import Mirror

    inp_dir, out_dir = Path(inp_dir), Path(out_dir)
    cam = json.loads((inp_dir / "camera.json").read_text())
    image = read_png(inp_dir / "input.png").astype(np.float32) / 255.0
    inp = MethodInput(cam["asset"], image, Camera.from_dict(cam), int(cam["seed"]), out_dir)
    rec = Mirror().reconstruct(inp)
    write_point_cloud(out_dir / "points.ply", rec.points, rec.colors, rec.normals)
    write_colored_mesh(out_dir / "mesh.ply", rec.mesh.vertices, rec.mesh.faces, rec.mesh.colors)
    print(f"{cam['asset']}: {len(rec.points)} points, {len(rec.mesh.faces)} faces ({sys.executable})")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
