"""Embedded sample garments: geometry sanity, files, reload with trimesh, determinism."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from gcdata import samples
from gcdata.samples import GARMENT_NAMES, OUTFITS, PART_NAMES, SAMPLE_NAMES, build_garment, write_samples


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def out0(tmp_path_factory):
    root = tmp_path_factory.mktemp("samples0")
    return root, write_samples(root, seed=0)


@pytest.fixture(scope="module")
def out_all(tmp_path_factory):
    """Every garment build_garment makes, written as the embedded samples are (the training-data ones too)."""
    root = tmp_path_factory.mktemp("samples_all")
    return root, write_samples(root, seed=0, names=list(GARMENT_NAMES))


@pytest.fixture(scope="module", params=GARMENT_NAMES)
def garment(request):
    return build_garment(request.param, seed=0)


def _mesh(g) -> trimesh.Trimesh:
    return trimesh.Trimesh(g.vertices, np.concatenate([p.faces for p in g.parts]), process=False)


# -- in-memory geometry ----------------------------------------------------------------------------------------------
def test_parts_and_sizes(garment):
    assert [p.name for p in garment.parts] == list(PART_NAMES[garment.name])
    outfit = garment.name in OUTFITS
    assert 3000 <= garment.n_faces <= (30000 if outfit else 20000)
    assert np.all(np.isfinite(garment.vertices))
    size = np.ptp(garment.bounds(), axis=0)
    assert np.all(np.abs(garment.bounds().mean(axis=0)) < 0.1)  # centred roughly at the origin
    for p in garment.parts:
        assert p.faces.shape == p.uv_faces.shape and p.faces.shape[1] == 3
        assert p.texture is not None and p.texture.dtype == np.uint8 and p.texture.shape == (512, 512, 3)
    assert (1.1 < size[1] < 1.8) if outfit else (0.5 < size[1] < 1.1)


def test_surface_is_clean_open_and_outward(garment):
    m = _mesh(garment)
    f = m.faces
    assert np.all(m.area_faces > 1e-8), "degenerate faces"
    assert len(np.unique(np.sort(f, axis=1), axis=0)) == len(f), "duplicate faces"
    assert m.is_winding_consistent
    assert not m.is_watertight
    _, counts = np.unique(np.sort(m.edges, axis=1), axis=0, return_counts=True)
    assert counts.max() <= 2, "non-manifold edges"
    assert (counts == 1).any(), "no open boundary"
    # outward: rays leaving along the face normal mostly escape, rays along the flipped normal mostly hit a wall
    rng = np.random.default_rng(0)
    idx = rng.choice(len(f), 300, replace=False)
    c, n = m.triangles_center[idx], m.face_normals[idx]
    ray = trimesh.ray.ray_triangle.RayMeshIntersector(m)
    out = 1.0 - ray.intersects_any(c + 1e-4 * n, n).mean()
    inward = 1.0 - ray.intersects_any(c - 1e-4 * n, -n).mean()
    assert out > 0.85 and inward < 0.3, (out, inward)


def test_uv_charts(garment):
    for p in garment.parts:
        used = p.uv[np.unique(p.uv_faces)]
        assert np.all(np.isfinite(used)) and used.min() >= 0.0 and used.max() <= 1.0
        t = p.uv[p.uv_faces]
        area_uv = 0.5 * ((t[:, 1, 0] - t[:, 0, 0]) * (t[:, 2, 1] - t[:, 0, 1])
                         - (t[:, 2, 0] - t[:, 0, 0]) * (t[:, 1, 1] - t[:, 0, 1]))
        assert np.all(area_uv > 0), f"{p.name}: flipped or degenerate UV triangles"
        tri = garment.vertices[p.faces]
        area_3d = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        ratio = area_3d / area_uv
        ratio /= np.median(ratio)
        lo, hi = np.percentile(ratio, [5, 95])
        assert lo > 0.3 and hi < 3.0, f"{p.name}: UV stretch {lo:.2f}..{hi:.2f}"


def test_proportions():
    size = {n: np.ptp(build_garment(n).bounds(), axis=0) for n in GARMENT_NAMES}
    w, h, d = size["tshirt"]
    assert 0.6 < h < 0.8 and w > 1.5 * d  # T-shirt ~0.7 m tall, wider than deep
    body = build_garment("tshirt").part("body")
    bw, bh, bd = np.ptp(build_garment("tshirt").vertices[np.unique(body.faces)], axis=0)
    assert bw > 1.5 * bd
    w, h, d = size["trousers"]
    assert 0.9 < h < 1.1 and h > 2 * w and w > d
    g = build_garment("skirt")
    v = g.vertices[np.unique(g.part("skirt").faces)]
    top, bottom = v[:, 1] > v[:, 1].max() - 0.02, v[:, 1] < v[:, 1].min() + 0.05
    assert np.ptp(v[bottom, 0]) > 1.5 * np.ptp(v[top, 0])  # A-line: the hem is much wider than the waist


def test_front_is_plus_z():
    g = build_garment("tshirt")
    v = g.vertices
    # the front neckline drops lower than the back one: the lowest neck point of the body is at +z
    collar = v[np.unique(g.part("collar").faces)]
    lowest = collar[np.argmin(collar[:, 1])]
    assert lowest[2] > 0.03
    # sleeves point outwards and down (A-pose)
    sl = v[np.unique(g.part("sleeves").faces)]
    assert sl[:, 0].max() > 0.4 and sl[:, 0].min() < -0.4
    assert sl[np.argmax(sl[:, 0]), 1] < 0.25


def test_no_global_rng():
    np.random.seed(1234)
    state = np.random.get_state()[1].copy()
    build_garment("skirt", seed=5, texture_size=64)
    assert np.array_equal(state, np.random.get_state()[1])


def test_fabrics_have_structure():
    for name, fn in samples.FABRICS.items():
        img = fn(np.random.default_rng(3), 128)
        assert img.shape == (128, 128, 3) and np.all((img >= 0) & (img <= 1)), name
        # structured, not noise: strong low-frequency content / repeated pattern vs white noise of the same variance
        g = img.mean(axis=2) - img.mean()
        spec = np.abs(np.fft.fft2(g)) ** 2
        spec[0, 0] = 0
        top = np.sort(spec.ravel())[::-1]
        assert top[:50].sum() / top.sum() > 0.2, name
        assert img.std() > 0.02, name


# -- files -----------------------------------------------------------------------------------------------------------
def test_write_samples_layout(out0, out_all):
    root, paths = out0
    assert [p.relative_to(root).as_posix() for p in paths] == [
        "tshirt/tshirt.obj", "trousers/trousers.obj", "skirt/skirt.obj", "tshirt_glb/tshirt.glb"]
    root, paths = out_all
    assert [p.relative_to(root).as_posix() for p in paths] == [f"{n}/{n}.obj" for n in GARMENT_NAMES]
    for name in GARMENT_NAMES:
        obj = (root / name / f"{name}.obj").read_text()
        mtl = (root / name / f"{name}.mtl").read_text()
        assert f"mtllib {name}.mtl" in obj
        for part in PART_NAMES[name]:
            assert f"usemtl {part}\n" in obj and f"newmtl {part}\n" in mtl
            assert f"map_Kd {name}_{part}.png\n" in mtl
            assert (root / name / f"{name}_{part}.png").is_file()
        assert not list((root / name).glob(".*")), "temporary files left behind"
        # 1-based v/vt indices in range
        nv = sum(1 for ln in obj.splitlines() if ln.startswith("v "))
        nt = sum(1 for ln in obj.splitlines() if ln.startswith("vt "))
        f = np.array([[int(x) for c in ln.split()[1:] for x in c.split("/")]
                      for ln in obj.splitlines() if ln.startswith("f ")])
        assert f[:, 0::2].min() == 1 and f[:, 0::2].max() == nv
        assert f[:, 1::2].min() >= 1 and f[:, 1::2].max() <= nt


@pytest.mark.parametrize("name", GARMENT_NAMES)
def test_obj_reloads_textured(out_all, name):
    root, _ = out_all
    scene = trimesh.load(root / name / f"{name}.obj")
    assert isinstance(scene, trimesh.Scene)
    assert set(scene.geometry) == set(PART_NAMES[name])
    for part, m in scene.geometry.items():
        assert isinstance(m.visual, trimesh.visual.TextureVisuals)
        assert m.visual.material.name == part
        assert m.visual.material.image is not None and m.visual.material.image.size == (512, 512)
        assert m.visual.uv is not None and len(m.visual.uv) == len(m.vertices)
        assert m.visual.uv.min() >= 0.0 and m.visual.uv.max() <= 1.0
        assert np.all(np.isfinite(m.vertices))
        assert not m.is_watertight
    whole = trimesh.util.concatenate(list(scene.geometry.values()))
    whole.merge_vertices(merge_tex=True, merge_norm=True)
    assert not whole.is_watertight
    assert len(whole.faces) == build_garment(name).n_faces


def test_obj_texture_lookup_matches_memory(out0):
    """A UV read back from the file samples the same texel as in memory (v up: row 0 of the PNG is v = 1)."""
    root, _ = out0
    g = build_garment("tshirt", seed=0)
    scene = trimesh.load(root / "tshirt" / "tshirt.obj")
    m = scene.geometry["body"]
    img = np.asarray(m.visual.material.image.convert("RGB"))
    assert np.array_equal(img, g.part("body").texture)
    col = m.visual.material.to_color(m.visual.uv)[:, :3]
    # trimesh's own lookup (v up) agrees with ours
    uv = m.visual.uv
    h, w = img.shape[:2]
    ours = img[np.clip(((1.0 - uv[:, 1]) * h).astype(int), 0, h - 1), np.clip((uv[:, 0] * w).astype(int), 0, w - 1)]
    assert np.mean(np.all(np.abs(col.astype(int) - ours.astype(int)) <= 40, axis=1)) > 0.9


def test_glb_reloads_with_texture(out0):
    root, _ = out0
    scene = trimesh.load(root / "tshirt_glb" / "tshirt.glb")
    assert isinstance(scene, trimesh.Scene)
    assert set(scene.geometry) == set(PART_NAMES["tshirt"])
    g = build_garment("tshirt", seed=0)
    for part, m in scene.geometry.items():
        mat = m.visual.material
        assert isinstance(m.visual, trimesh.visual.TextureVisuals)
        assert mat.baseColorTexture is not None
        assert np.array_equal(np.asarray(mat.baseColorTexture.convert("RGB")), g.part(part).texture)
        assert m.visual.uv.min() >= 0.0 and m.visual.uv.max() <= 1.0
        assert len(m.faces) == len(g.part(part).faces)
    b = np.concatenate([m.bounds for m in scene.geometry.values()])
    assert np.allclose([b[:, i].min() for i in range(3)], g.bounds()[0], atol=1e-5)


def test_same_seed_byte_identical(out0, tmp_path):
    root, _ = out0
    write_samples(tmp_path, seed=0)
    assert _files(tmp_path) == _files(root)


def test_other_seed_other_textures(out0, tmp_path):
    root, _ = out0
    write_samples(tmp_path, seed=1, names=["tshirt", "skirt"])
    a, b = _files(root), _files(tmp_path)
    pngs = [k for k in b if k.endswith(".png")]
    assert pngs and all(a[k] != b[k] for k in pngs)
    assert a["tshirt/tshirt.obj"] == b["tshirt/tshirt.obj"]  # the geometry does not depend on the seed


def test_names_subset_and_unknown(tmp_path):
    paths = write_samples(tmp_path, names=["skirt"], texture_size=64)
    assert [p.name for p in paths] == ["skirt.obj"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["skirt"]
    with pytest.raises(ValueError, match="unknown sample"):
        write_samples(tmp_path, names=["poncho"])
    with pytest.raises(ValueError, match="unknown sample garment"):
        build_garment("poncho")
    assert {n for n in SAMPLE_NAMES if not n.endswith("_glb")} <= set(GARMENT_NAMES)


def test_training_garments_are_the_samples_other_lengths_and_outfits():
    """Long sleeves reach further than short ones, shorts end above the knee, an outfit is its top over its bottom
    (the top's hem over the bottom's waistband) and holds both pieces' faces."""
    def extent(name, part):
        g = build_garment(name, texture_size=8)
        return g.vertices[np.unique(g.part(part).faces)]

    assert extent("longsleeve", "sleeves")[:, 0].max() > extent("tshirt", "sleeves")[:, 0].max() + 0.2
    assert np.ptp(extent("shorts", "left_leg")[:, 1]) < 0.5 * np.ptp(extent("trousers", "left_leg")[:, 1])
    # a pencil skirt's hem is no wider than its hips (the A-line skirt's is much wider); a jacket is looser and
    # longer than the long-sleeved shirt; the dresses reach below the T-shirt's hem by more than 0.25 m
    for name, hem_over_hips in (("pencilskirt", (0.8, 1.0)), ("skirt", (1.3, 2.0))):
        v = extent(name, "skirt")
        hips = v[v[:, 1] > v[:, 1].max() - 0.2]
        hem = v[v[:, 1] < v[:, 1].min() + 0.03]
        assert hem_over_hips[0] < np.ptp(hem[:, 0]) / np.ptp(hips[:, 0]) < hem_over_hips[1], name
    jacket, shirt = extent("jacket", "body"), extent("longsleeve", "body")
    assert np.ptp(jacket[:, 0]) > 1.05 * np.ptp(shirt[:, 0]) and np.ptp(jacket[:, 1]) > np.ptp(shirt[:, 1]) + 0.1
    for name in ("dress", "sheathdress"):
        assert np.ptp(extent(name, "body")[:, 1]) > np.ptp(extent("tshirt", "body")[:, 1]) + 0.25, name
    assert "sleeves" not in PART_NAMES["dress"] and "sleeves" in PART_NAMES["sheathdress"]
    for name, (top, bottom) in OUTFITS.items():
        g = build_garment(name, texture_size=8)
        assert g.n_faces == build_garment(top, texture_size=8).n_faces + build_garment(bottom, texture_size=8).n_faces
        body, band = extent(name, "body"), extent(name, "waistband")
        assert body[:, 1].min() < band[:, 1].max() < body[:, 1].min() + 0.15, name  # the hem over the waistband
        below = [p.name for p in g.parts if p.name not in PART_NAMES[top]]
        assert min(extent(name, p)[:, 1].min() for p in below) < body[:, 1].min() - 0.1, name  # the bottom below


def test_samples_command_writes_the_named_garments(tmp_path, capsys):
    """`gcdata samples OUT --garments ...` writes those garments (the default stays the embedded samples); an
    unknown name is refused by the parser, naming the choices."""
    from gcdata.cli import main

    assert main(["samples", str(tmp_path / "a"), "--garments", "shorts", "tshirt_skirt"]) == 0
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["shorts", "tshirt_skirt"]
    assert capsys.readouterr().out.split() == [str(tmp_path / "a" / n / f"{n}.obj") for n in ("shorts", "tshirt_skirt")]
    with pytest.raises(SystemExit):
        main(["samples", str(tmp_path / "b"), "--garments", "poncho"])
    assert "invalid choice: 'poncho'" in capsys.readouterr().err and not (tmp_path / "b").exists()
