"""Geometric self-check of the Cycles peer's output against the toolkit's camera model (project venv: trimesh, embree).

    python benchmarks/peers/check_cycles.py --mesh garment.obj --cameras cams.json --out DIR [--tol-px 1.0]

For every view in cams.json, with the OpenCV pinhole model of gcdata/camera.py:

* extent: the projected mesh vertices' u/v range vs the alpha silhouette's extent (alpha >= 0.5 at pixel
  centres); the extreme of a projected triangle is at a vertex, so these agree to the pixel when the camera matches;
* mask: rays through pixel centres (gcdata Camera.rays) cast into the mesh vs the alpha mask (IoU, XOR pixels);
* depth: Cycles' Depth pass vs the ray-cast z-depth on fully covered pixels;
* normal: Cycles' Normal pass vs the ray-cast face normal turned towards the camera;
* texture: correlation of the rendered luminance with the texture albedo at the hit UV, and with a left-right
  mirrored image as a control (a mirrored camera or flipped UVs would swap which is higher).

Exits non-zero if the extent is off by more than --tol-px or the mask IoU is below 0.98.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from gcdata.camera import Camera, Intrinsics  # noqa: E402
from gcdata.imageio import read_exr, read_png, srgb_to_linear  # noqa: E402


def _lum(rgb):
    return rgb[..., :3] @ np.array([0.2126, 0.7152, 0.0722])


def check_view(mesh, texture, view, out_dir: Path, tol_px: float) -> tuple[bool, dict]:
    k = Intrinsics.from_fov(view["fov_x_deg"], view["width"], view["height"])
    cam = Camera(k, np.array(view["c2w_opencv"], dtype=np.float64))
    rgba = read_png(out_dir / f"{view['name']}.png")
    alpha = rgba[..., 3].astype(np.float64) / 255.0
    res = {"name": view["name"]}

    # 1. silhouette extent vs projected vertices (corner convention: pixel col c covers [c, c+1))
    uv, _ = cam.project(mesh.vertices)
    cov = alpha >= 0.5
    rows, cols = np.nonzero(cov)
    sil = np.array([cols.min(), cols.max() + 1, rows.min(), rows.max() + 1], dtype=np.float64)
    proj = np.array([uv[:, 0].min(), uv[:, 0].max(), uv[:, 1].min(), uv[:, 1].max()])
    res["extent_silhouette_px"] = sil.tolist()
    res["extent_projected_px"] = np.round(proj, 2).tolist()
    res["extent_max_err_px"] = float(np.max(np.abs(sil - proj)))
    # the bounding-box corners, for reference (a box is wider than the garment's silhouette)
    lo, hi = mesh.bounds
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    cuv, _ = cam.project(corners)
    res["bbox_corners_uv_range_px"] = np.round([cuv[:, 0].min(), cuv[:, 0].max(), cuv[:, 1].min(), cuv[:, 1].max()], 2).tolist()

    # 2. ray-cast mask
    o, d = cam.rays()
    tri, ray, loc = mesh.ray.intersects_id(o, d, multiple_hits=False, return_locations=True)
    h, w = cam.height, cam.width
    hit = np.zeros(h * w, bool)
    hit[ray] = True
    hit = hit.reshape(h, w)
    inter, union = np.logical_and(hit, cov).sum(), np.logical_or(hit, cov).sum()
    res["mask_iou"] = float(inter / union)
    res["mask_xor_px"] = int(np.logical_xor(hit, cov).sum())

    # 3. depth (z-depth of the ray-cast hit) and 4. normals, on pixels Cycles saw as fully covered
    exr = read_exr(out_dir / f"{view['name']}.exr")
    zc = exr["Depth.V"].reshape(-1)
    ncy = np.stack([exr["Normal.X"], exr["Normal.Y"], exr["Normal.Z"]], -1).reshape(-1, 3)
    a_exr = exr["Alpha.V"].reshape(-1)
    z_ray = np.full(h * w, np.nan)
    z_ray[ray] = cam.world_to_camera(loc)[:, 2]
    n_ray = np.full((h * w, 3), np.nan)
    fn = mesh.face_normals[tri]
    fn *= -np.sign(np.sum(fn * d[ray], axis=1))[:, None]  # towards the camera
    n_ray[ray] = fn
    full = (a_exr > 0.999) & hit.reshape(-1)
    dz = np.abs(zc[full] - z_ray[full])
    res["depth_abs_err_median"] = float(np.median(dz))
    res["depth_abs_err_p95"] = float(np.percentile(dz, 95))
    nn = ncy[full] / np.linalg.norm(ncy[full], axis=1, keepdims=True)
    ang = np.degrees(np.arccos(np.clip(np.sum(nn * n_ray[full], 1), -1, 1)))
    res["normal_angle_err_median_deg"] = float(np.median(ang))
    res["depth_background_value"] = float(np.median(zc[a_exr == 0])) if np.any(a_exr == 0) else None

    # 5. texture orientation: rendered (linear) luminance vs albedo at the hit's UV
    if texture is not None and mesh.visual.uv is not None:
        bary = trimesh.triangles.points_to_barycentric(mesh.triangles[tri], loc)
        fuv = mesh.visual.uv[mesh.faces[tri]]
        huv = np.einsum("ij,ijk->ik", bary, fuv)
        th, tw = texture.shape[:2]
        tx = np.clip((huv[:, 0] % 1.0) * tw, 0, tw - 1).astype(int)
        ty = np.clip((1.0 - huv[:, 1] % 1.0) * th, 0, th - 1).astype(int)
        albedo = np.full(h * w, np.nan)
        albedo[ray] = _lum(srgb_to_linear(texture[ty, tx, :3] / 255.0))
        img = _lum(exr["Image"]).reshape(-1)
        m = full
        res["texture_corr"] = float(np.corrcoef(img[m], albedo[m])[0, 1])
        img_m = _lum(exr["Image"][:, ::-1]).reshape(-1)
        mm = m & (a_exr.reshape(h, w)[:, ::-1].reshape(-1) > 0.999)
        res["texture_corr_mirrored_control"] = float(np.corrcoef(img_m[mm], albedo[mm])[0, 1])

    ok = res["extent_max_err_px"] <= tol_px and res["mask_iou"] >= 0.98
    return ok, res


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--mesh", required=True)
    p.add_argument("--cameras", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--tol-px", type=float, default=1.0)
    a = p.parse_args()
    mesh = trimesh.load(a.mesh, force="mesh", process=False)
    texture = None
    mat = getattr(mesh.visual, "material", None)
    if mat is not None and getattr(mat, "image", None) is not None:
        texture = np.asarray(mat.image.convert("RGB"))
    views = json.loads(Path(a.cameras).read_text())["views"]
    all_ok = True
    for v in views:
        ok, res = check_view(mesh, texture, v, Path(a.out), a.tol_px)
        all_ok &= ok
        print(("OK  " if ok else "FAIL"), json.dumps(res))
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
