"""Open3D side of benchmarks/metrics_speed.py (run with the interpreter of benchmarks/peers/setup_open3d.sh).

Serve mode: the first stdin line is JSON {"vertices": npy, "faces": npy, "points": {name: npy}, "out": dir}; the
scene is built and warmed (its BVH is built lazily on the first query), each point set's distances are saved to
OUT/NAME.npy for the value check, and "ready" is printed. Then every stdin line names a point set; the reply is the
seconds of one compute_distance call on it.
"""
import json
import sys
import time
from pathlib import Path

import numpy as np
import open3d as o3d


def main():
    cfg = json.loads(sys.stdin.readline())
    v = np.load(cfg["vertices"]).astype(np.float32)
    f = np.load(cfg["faces"]).astype(np.uint32)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(v), o3d.core.Tensor(f))
    points = {k: o3d.core.Tensor(np.load(p).astype(np.float32)) for k, p in cfg["points"].items()}
    for name, q in points.items():
        np.save(Path(cfg["out"]) / f"{name}.npy", scene.compute_distance(q).numpy())
    print("ready", flush=True)
    for line in sys.stdin:
        q = points[line.strip()]
        t = time.perf_counter()
        scene.compute_distance(q)
        print(time.perf_counter() - t, flush=True)


if __name__ == "__main__":
    main()
