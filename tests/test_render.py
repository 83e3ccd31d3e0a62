"""gcdata render against geometry it did not compute itself, on every shared asset."""
import json
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import ASSETS, ROOT, SMALL, children, require_shared, shared_assets

from gcdata.camera import Camera
from gcdata.imageio import read_png, srgb_to_linear
from gcdata.layout.render import AssetDir


def _normalised_mesh(asset_dir: AssetDir):
    """The ground-truth mesh the render folder carries (mesh.glb, normalised frame)."""
    a = asset_dir.load_mesh()
    v, f, part = a.merged()
    return v, f, a, part


@pytest.mark.parametrize("entry", shared_assets(), ids=lambda e: e["id"])
def test_depth_is_geometry(small_render_dir, entry):
    """Unproject every mask pixel of every view with cameras.json: >= 99.9% lie within 1e-4 of the mesh surface."""
    from gceval.metrics.chamfer import point_to_mesh_distance

    adir = AssetDir(small_render_dir / entry["id"])
    v, f, _, _ = _normalised_mesh(adir)
    pts = []
    for view in adir.views():
        depth, mask = adir.read_depth(view.files), adir.read_mask(view.files)
        assert mask.sum() > 50, f"{entry['id']} {view['name']}: almost empty view"
        assert np.all(depth[~mask] == 0.0) and np.all(depth[mask] > 0)
        p, _ = view.camera.unproject_depth_map(depth, mask)
        pts.append(p)
    pts = np.concatenate(pts)
    d = point_to_mesh_distance(pts, v, f)
    frac = float(np.mean(d < 1e-4))
    assert frac >= 0.999, f"{entry['id']}: only {frac:.5f} of {len(d)} depth points within 1e-4 (max {d.max():.2e})"


@pytest.mark.parametrize("entry", shared_assets()[:3] + shared_assets()[-3:], ids=lambda e: e["id"])
def test_reprojection_between_views_within_one_pixel(small_render_dir, entry):
    adir = AssetDir(small_render_dir / entry["id"])
    views = adir.views()
    a, b = views[0], views[1]  # zigzag 0 and +60
    da, ma = adir.read_depth(a.files), adir.read_mask(a.files)
    db, mb = adir.read_depth(b.files), adir.read_mask(b.files)
    ca, cb = a.camera, b.camera
    pts, pix = ca.unproject_depth_map(da, ma)
    uv, z = cb.project(pts)
    col, row = np.floor(uv[:, 0]).astype(int), np.floor(uv[:, 1]).astype(int)
    inside = (col >= 0) & (col < cb.width) & (row >= 0) & (row < cb.height)
    col, row, z, pix, uv = col[inside], row[inside], z[inside], pix[inside], uv[inside]
    seen = mb[row, col] & (np.abs(db[row, col] - z) < 2e-3)  # visible in b (not occluded)
    assert seen.sum() > 100
    back = cb.unproject(np.stack([col[seen] + 0.5, row[seen] + 0.5], 1), db[row[seen], col[seen]])
    uva, _ = ca.project(back)
    err = np.linalg.norm(uva - (pix[seen][:, ::-1] + 0.5), axis=1)
    assert np.quantile(err, 0.99) < 1.0, f"99th percentile reprojection error {np.quantile(err, 0.99):.3f} px"


def test_rgb_alpha_matches_geometry_mask(small_render_dir):
    """The Mitsuba film and the pixel-centre rays agree on the pixel grid (a half-pixel shift would not)."""
    require_shared()
    adir = AssetDir(small_render_dir / "female_casualsuit01")
    for view in adir.views():
        alpha = adir.read_rgba(view.files)[..., 3]
        mask = adir.read_mask(view.files)
        disagree = ((alpha > 0.5) != mask).sum()
        boundary = (np.abs(np.diff(mask.astype(int), axis=0)).sum() + np.abs(np.diff(mask.astype(int), axis=1)).sum())
        assert disagree < 0.25 * boundary, f"{view['name']}: {disagree} disagreeing pixels, boundary {boundary}"
        assert np.mean(alpha[mask] > 0) > 0.99  # at 4 spp a thin strand can miss every sample


def _texture_lookup(tex: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear lookup with the OBJ convention (v up: row 0 is v = 1), repeat wrap; linear RGB out."""
    h, w = tex.shape[:2]
    lin = srgb_to_linear(tex.astype(np.float64) / 255.0)
    x = (uv[:, 0] % 1.0) * w - 0.5
    y = (1.0 - (uv[:, 1] % 1.0)) * h - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    g = lambda yy, xx: lin[yy % h, xx % w]
    return (g(y0, x0) * (1 - fx) * (1 - fy) + g(y0, x0 + 1) * fx * (1 - fy) + g(y0 + 1, x0) * (1 - fx) * fy
            + g(y0 + 1, x0 + 1) * fx * fy)


def _expected_colour(cam: Camera, v, f, uv_vertex, tex, flip_v=False, sub=4):
    """Mean texture colour over each pixel, from Embree rays (trimesh/embreex) through a sub x sub grid per pixel."""
    import trimesh

    mesh = trimesh.Trimesh(v, f, process=False)
    inter = trimesh.ray.ray_pyembree.RayMeshIntersector(mesh)
    offs = (np.arange(sub) + 0.5) / sub
    acc = np.zeros((cam.height * cam.width, 3))
    hits = np.zeros(cam.height * cam.width)
    for oy in offs:
        for ox in offs:
            pix = cam.pixel_centers().reshape(-1, 2) - 0.5 + np.array([ox, oy])
            d = cam.camera_directions(pix) @ cam.c2w[:3, :3].T
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            o = np.broadcast_to(cam.center, d.shape)
            tri, ray, loc = inter.intersects_id(o, d, multiple_hits=False, return_locations=True)
            bary = trimesh.triangles.points_to_barycentric(v[f[tri]], loc)
            uv = np.einsum("nk,nkj->nj", bary, uv_vertex[f[tri]])
            if flip_v:
                uv[:, 1] = 1.0 - uv[:, 1]
            acc[ray] += _texture_lookup(tex, uv)
            hits[ray] += 1
    full = hits == sub * sub
    return (acc / np.maximum(hits, 1)[:, None]).reshape(cam.height, cam.width, 3), full.reshape(cam.height, cam.width)


@pytest.mark.parametrize("asset_id", ["female_casualsuit01", "spot", "female_casualsuit02_glb", "male_casualsuit03_usdz"])
def test_rgb_shows_the_asset_texture(tmp_path, asset_id):
    """Each pixel's colour is the texture colour at the hit point's UV times a grey shading factor (under the uniform
    environment, where that factor is ambient occlusion only; the sky's shading is tested in test_lighting.py)."""
    require_shared()
    from gcdata.render import load_render_config, render_dataset

    entry = next(e for e in shared_assets() if e["id"] == asset_id)
    cfg = load_render_config(None, {"resolution": 160, "spp": 64, "trajectories": ["zigzag"], "lighting": "uniform"})
    summary = render_dataset([ASSETS / entry["path"]], tmp_path, cfg, show_progress=False)
    assert summary.ok, summary.text()
    adir = AssetDir(tmp_path / summary.done[0])
    v, f, asset, part = _normalised_mesh(adir)
    assert len(asset.parts) == 1
    uv_vertex, tex = asset.parts[0].uv, asset.parts[0].material.texture
    view = adir.views()[0]
    rgba = adir.read_rgba(view.files)
    rendered = srgb_to_linear(rgba[..., :3].astype(np.float64))
    results = {}
    for flip in (False, True):
        expected, full = _expected_colour(view.camera, v, f, uv_vertex, tex, flip_v=flip)
        sel = full & (rgba[..., 3] > 0.999)
        r, e = rendered[sel], expected[sel]
        s = np.sum(r * e, 1) / np.maximum(np.sum(e * e, 1), 1e-12)  # per-pixel grey shading factor
        resid = np.linalg.norm(r - s[:, None] * e, axis=1) / np.maximum(np.linalg.norm(r, axis=1), 1e-6)
        corr = np.corrcoef(r.ravel(), e.ravel())[0, 1]
        results[flip] = (float(np.median(resid)), float(corr), float(np.median(s)))
    print(asset_id, "median residual, correlation, median shading (as is / v flipped):", results)
    med, corr, shade = results[False]
    assert 0.3 < shade <= 1.05, results
    assert med < 0.06 and corr > 0.9, results
    # negative control: the same comparison with the texture flipped vertically is clearly worse
    assert results[True][1] < corr - 0.1 or results[True][0] > 2 * med, results


def test_same_seed_same_bytes_in_any_batch_order(tmp_path):
    require_shared()
    from gcdata.render import load_render_config, render_dataset

    cfg = load_render_config(None, {"resolution": 64, "spp": 4, "random_views": 1})
    spot = ASSETS / "objects/spot/spot.obj"
    render_dataset([spot], tmp_path / "alone", cfg, show_progress=False)
    render_dataset([ASSETS / "garments_ply", ASSETS / "objects"], tmp_path / "batch", cfg, show_progress=False)
    a, b = tmp_path / "alone/spot", tmp_path / "batch/spot"
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert len(files) > 10
    for rel in files:
        if rel.name == "meta.json":  # identical except for the timings and the path relative to the root given
            ma, mb = json.loads((a / rel).read_text()), json.loads((b / rel).read_text())
            assert (ma["source"].pop("path"), mb["source"].pop("path")) == ("spot.obj", "spot/spot.obj")
            assert ma.pop("timings") and mb.pop("timings") and ma == mb
            continue
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), f"{rel} differs"
    meta = json.loads((a / "meta.json").read_text())
    assert meta["seed"] == 0 and len(meta["random_rotation_euler_xyz_deg"]) == 3


def test_outputs_contract(small_render_dir):
    require_shared()
    adir = AssetDir(small_render_dir / "spot")
    tf = json.loads(adir.transforms_path.read_text())
    for k in ("fl_x", "fl_y", "cx", "cy", "w", "h", "frames"):
        assert k in tf
    assert tf["w"] == SMALL["resolution"] and len(tf["frames"]) == 6 + SMALL["random_views"]
    for fr in tf["frames"]:
        for k in ("file_path", "depth_file_path", "mask_path"):
            assert (adir.root / fr[k]).is_file()
        m = np.array(fr["transform_matrix"])
        # OpenGL: the camera looks down its -z axis, here towards the origin
        to_origin = -m[:3, 3] / np.linalg.norm(m[:3, 3])
        assert np.dot(-m[:3, 2], to_origin) > 0.999
    meta = adir.meta()
    M = np.array(meta["normalization"]["matrix"])
    assert M.shape == (4, 4) and meta["status"] == "complete" and meta["variant"]
    rgb = read_png(adir.root / tf["frames"][0]["file_path"])
    assert rgb.shape == (SMALL["resolution"], SMALL["resolution"], 4)
    index = json.loads((small_render_dir / "index.json").read_text())
    assert {e["id"] for e in shared_assets()} <= set(index["assets"])


def test_rerun_skips_and_force_redoes(tmp_path):
    require_shared()
    from gcdata.cli import main

    args = ["render", str(ASSETS / "objects"), str(tmp_path), "--resolution", "32", "--spp", "1", "--quiet"]
    assert main(args) == 0
    meta = tmp_path / "spot/meta.json"
    t0 = meta.stat().st_mtime_ns
    assert main(args) == 0
    assert meta.stat().st_mtime_ns == t0
    assert main(args + ["--force"]) == 0
    assert meta.stat().st_mtime_ns != t0


def test_bad_assets_do_not_stop_the_batch(tmp_path, capsys):
    require_shared()
    from gcdata.cli import main

    src = tmp_path / "in"
    src.mkdir()
    (src / "empty.obj").write_bytes(b"")
    (src / "cloud.ply").write_text("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                                   "property float z\nend_header\n0 0 0\n")
    (src / "notes.stl").write_text("solid\nendsolid\n")  # not an asset suffix: ignored by discovery
    import shutil
    for name in ("spot.obj", "spot.mtl", "spot_texture.png"):
        shutil.copy(ASSETS / "objects/spot" / name, src / name)
    rc = main(["render", str(src), str(tmp_path / "out"), "--resolution", "32", "--spp", "1", "--quiet"])
    out = capsys.readouterr()
    assert rc == 1
    assert "1 rendered" in out.out and "2 failed" in out.out
    assert "empty.obj: empty file" in out.out and "point cloud without faces" in out.out
    index = json.loads((tmp_path / "out/index.json").read_text())
    assert index["assets"]["spot"]["status"] == "complete" and index["assets"]["empty"]["status"] == "failed"


def test_killed_run_resumes_without_redoing_finished_assets(tmp_path):
    """Kill a batch after its first asset is complete; the re-run keeps that asset's files and renders the rest."""
    require_shared()
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "gcdata.cli", "render", str(ASSETS / "garments"), str(out), "--resolution", "64",
           "--spp", "2", "--quiet"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    done = []
    while time.time() < deadline:
        done = [p for p in out.glob("*/meta.json")]
        if done:
            break
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    assert done, "no asset finished within 120 s"
    finished = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("*/meta.json")}
    assert len(finished) < 12, "the run finished before it could be killed"
    rc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert rc.returncode == 0, rc.stdout + rc.stderr
    assert f"{len(finished)} already complete" in rc.stdout
    for aid, t in finished.items():
        assert (out / aid / "meta.json").stat().st_mtime_ns == t
    assert len(list(out.glob("*/meta.json"))) == 12
    for p in out.glob("*/meta.json"):
        AssetDir(p.parent).views()  # every asset readable


def test_workers_give_the_same_bytes(tmp_path):
    require_shared()
    from gcdata.render import load_render_config, render_dataset

    base = {"resolution": 48, "spp": 2, "random_views": 1}
    s1 = render_dataset([ASSETS / "objects", ASSETS / "garments_ply"], tmp_path / "w1", load_render_config(None, base), show_progress=False)
    s2 = render_dataset([ASSETS / "objects", ASSETS / "garments_ply"], tmp_path / "w2",
                        load_render_config(None, {**base, "workers": 2}), show_progress=False)
    assert s1.ok and s2.ok and sorted(s1.done) == sorted(s2.done)
    for p in (tmp_path / "w1").rglob("*.png"):
        assert p.read_bytes() == (tmp_path / "w2" / p.relative_to(tmp_path / "w1")).read_bytes()


def test_a_killed_worker_loses_only_its_asset(tmp_path):
    """SIGKILL one worker process mid-batch: that asset is reported failed, every other asset completes."""
    require_shared()
    import os
    import signal

    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "gcdata.cli", "render", str(ASSETS / "garments"), str(out), "--resolution", "64",
           "--spp", "2", "--workers", "2", "--quiet"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed = None
    deadline = time.time() + 120
    while killed is None and time.time() < deadline and proc.poll() is None:
        kids = [k for k in children(proc.pid) if "spawn_main" in open(f"/proc/{k}/cmdline").read().replace("\0", " ")]
        if kids and list(out.glob("*/rgb/*.png")):
            killed = kids[0]
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.05)
    stdout, stderr = proc.communicate(timeout=300)
    assert killed is not None, "no worker seen"
    assert proc.returncode == 1, stdout + stderr
    assert "11 rendered" in stdout and "1 failed" in stdout and "worker process died" in stdout, stdout
    assert len(list(out.glob("*/meta.json"))) == 11


@pytest.mark.parametrize("asset_id", ["spot", "female_casualsuit02_glb"])
def test_albedo_pass_is_the_texture_at_the_hit(asset_id):
    """The unlit pass that shows reconstructions: each pixel is the mean texture colour over its 4x4 sub-pixel rays,
    as independent Embree rays and a bilinear texture lookup give it (no shading factor at all)."""
    require_shared()
    from gcdata.camera import Intrinsics, orbit_camera
    from gcdata.exchange import load_asset
    from gcdata.normalize import normalization_matrix
    from gcdata.render.scene import SceneRenderer
    from gcdata.render.variant import choose_variant

    choose_variant()
    entry = next(e for e in shared_assets() if e["id"] == asset_id)
    a = load_asset(ASSETS / entry["path"])
    m, _ = normalization_matrix(a)
    a = a.transformed(m)
    cam = orbit_camera(Intrinsics.from_fov(40, 120), 35.0, 15.0, 2.0)
    img = SceneRenderer(a).render_albedo(cam, 4)
    v, f, _ = a.merged()
    expected, full = _expected_colour(cam, v, f, a.parts[0].uv, a.parts[0].material.texture)
    sel = full & (img[..., 3] > 0.999)
    err = np.abs(img[sel, :3] - expected[sel] * a.parts[0].material.base_color)
    print(asset_id, f"albedo vs Embree + texture lookup: median {np.median(err):.1e}, p99 {np.quantile(err, 0.99):.1e}")
    assert sel.sum() > 1000 and np.median(err) < 1e-4 and np.quantile(err, 0.99) < 5e-3


def test_albedo_rays_only_through_the_assets_box_give_the_same_image(tmp_path):
    """render_albedo casts rays only through the pixels the asset's projected bounding box covers; the image is the
    one the whole frame's rays give, bit for bit, whether the garment is framed, cut by the frame's edge, seen from
    inside its box (a corner behind the camera: the whole frame) or behind the camera (nothing)."""
    from gcdata.camera import Intrinsics, orbit_camera
    from gcdata.exchange import load_asset
    from gcdata.normalize import normalization_matrix
    from gcdata.render.scene import SceneRenderer
    from gcdata.render.variant import choose_variant
    from gcdata.samples import write_samples

    choose_variant()
    write_samples(tmp_path, names=["tshirt"])
    a = load_asset(tmp_path / "tshirt" / "tshirt.obj")
    a = a.transformed(normalization_matrix(a)[0])
    r = SceneRenderer(a)
    k = Intrinsics.from_fov(40, 96)
    shifted = Intrinsics(k.fx, k.fy, 8.0, k.cy, k.width, k.height)  # the garment's centre 8 px from the left edge
    cams = {"framed": orbit_camera(k, 30.0, 10.0, 2.0), "cut by the edge": orbit_camera(shifted, 0.0, 0.0, 2.0),
            "inside the box": orbit_camera(k, 0.0, 0.0, 0.05)}
    away = orbit_camera(k, 0.0, 0.0, 2.0)
    away = Camera(away.intrinsics, away.c2w @ np.diag([-1.0, 1.0, -1.0, 1.0]))  # turned round: looking away
    cams["looking away"] = away
    whole = lambda cam, margin=2: (0, 0, cam.width, cam.height)
    for name, cam in cams.items():
        box = r.pixel_box(cam)
        got = r.render_albedo(cam, 3)
        r.pixel_box = whole
        ref = r.render_albedo(cam, 3)
        del r.pixel_box
        assert np.array_equal(got, ref), name
        print(f"[albedo box] {name}: box {box}, garment pixels {int((ref[..., 3] > 0).sum())}")
        if name == "framed":
            assert box is not None and (box[2] - box[0]) * (box[3] - box[1]) < 0.8 * 96 * 96 and ref[..., 3].sum() > 100
        if name == "cut by the edge":
            assert box is not None and box[0] == 0 and box[2] < 96 and ref[:, 0, 3].any()
        if name == "inside the box":
            assert box == (0, 0, 96, 96)
        if name == "looking away":
            assert box is None and not ref.any()


@pytest.mark.parametrize("cx,cy", [(8.0, 48.0), (48.0, 20.0), (70.0, 60.0)])
def test_rgb_pass_follows_an_off_centre_principal_point(tmp_path, cx, cy):
    """The lit RGB pass (Mitsuba's sensor) and the geometry pass (the toolkit's own pixel-centre rays) see the garment
    at the same pixels when the principal point is off the image centre -- a method's own cameras may have one, and
    the ground truth is rendered there. (The sensor's offset once had the wrong sign: the image was mirrored about
    the centre, 60-70% of the pixels agreeing.)"""
    from gcdata.camera import Intrinsics, orbit_camera
    from gcdata.exchange import load_asset
    from gcdata.normalize import normalization_matrix
    from gcdata.render.scene import RenderSettings, SceneRenderer
    from gcdata.render.variant import choose_variant
    from gcdata.samples import write_samples

    choose_variant()
    write_samples(tmp_path, names=["tshirt"])
    a = load_asset(tmp_path / "tshirt" / "tshirt.obj")
    r = SceneRenderer(a.transformed(normalization_matrix(a)[0]), RenderSettings(spp=64))
    k = Intrinsics.from_fov(40, 96)
    cam = orbit_camera(Intrinsics(k.fx, k.fy, cx, cy, k.width, k.height), 20.0, 5.0, 2.0)
    _, mask, _, _ = r.render_geometry(cam)
    alpha = r.render_rgba(cam, seed=1)[..., 3]
    assert mask.sum() > 200
    agree = float(((alpha > 0.5) == mask).mean())
    assert agree > 0.99, agree


def test_rgb_rays_only_through_the_box_give_the_same_image_in_expectation(tmp_path):
    """With rays_in_box the RGB pass renders only the pixels of the garment's projected bounding box: the pixels
    outside are exactly 0 (as a whole-frame render gives them: emitters are hidden); inside, the image agrees with a
    whole-frame render's to the noise, at the same noise level (both against a 1024-spp reference), though as another
    draw; the same seed gives the same bytes; and the key enters a render's settings only when on."""
    from gcdata.camera import Intrinsics, orbit_camera
    from gcdata.exchange import load_asset
    from gcdata.normalize import normalization_matrix
    from gcdata.render import RenderConfig
    from gcdata.render.scene import RenderSettings, SceneRenderer
    from gcdata.render.variant import choose_variant
    from gcdata.samples import write_samples

    choose_variant()
    write_samples(tmp_path, names=["tshirt"])
    a = load_asset(tmp_path / "tshirt" / "tshirt.obj")
    a = a.transformed(normalization_matrix(a)[0])
    k = Intrinsics.from_fov(40, 96)
    shifted = Intrinsics(k.fx, k.fy, 8.0, k.cy, k.width, k.height)
    full, boxed = SceneRenderer(a, RenderSettings(spp=16)), SceneRenderer(a, RenderSettings(spp=16, rays_in_box=True))
    for name, cam in {"framed": orbit_camera(k, 30.0, 10.0, 2.0),
                      "cut by the edge": orbit_camera(shifted, 0.0, 0.0, 2.0)}.items():
        x0, y0, x1, y1 = full.pixel_box(cam)
        ref, got = full.render_rgba(cam, seed=5), boxed.render_rgba(cam, seed=5)
        outside = np.ones(ref.shape[:2], bool)
        outside[y0:y1, x0:x1] = False
        assert not got[outside].any() and not ref[outside].any(), name
        assert not np.array_equal(got, ref), name  # another draw of the noise
        truth = full.render_rgba(cam, seed=99, spp=1024)
        e_full, e_box = float(np.abs(ref - truth).mean()), float(np.abs(got - truth).mean())
        assert e_box < 1.3 * e_full and abs(float(got[..., 3].sum() - truth[..., 3].sum())) < 0.01 * truth[..., 3].sum(), \
            (name, e_full, e_box)
        assert np.array_equal(boxed.render_rgba(cam, seed=5), got), name
        print(f"[rgb box] {name}: box {x1 - x0}x{y1 - y0} of 96x96, mean |error| whole frame {e_full:.5f}, box {e_box:.5f}")
    assert RenderConfig().output_settings()["rays_in_box"] is True  # the default
    assert "rays_in_box" not in RenderConfig(rays_in_box=False).output_settings()  # as renders made before the key


def test_settings_of_render_refuses_a_rays_in_box_that_is_not_a_bool():
    """A hand-edited meta.json whose rays_in_box is a string ("false" would read as on) is refused, naming the file;
    true, false and absent (renders made before the key: whole-frame) are read as they are."""
    from gcdata.errors import LayoutError
    from gcdata.render.scene import settings_of_render

    assert settings_of_render({"settings": {"rays_in_box": True}}).rays_in_box is True
    assert settings_of_render({"settings": {"rays_in_box": False}}).rays_in_box is False
    assert settings_of_render({"settings": {}}).rays_in_box is False
    with pytest.raises(LayoutError, match=r"x/meta\.json: settings\.rays_in_box must be true or false, got 'false'"):
        settings_of_render({"settings": {"rays_in_box": "false"}}, where="x/meta.json")
