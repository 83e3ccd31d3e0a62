"""The asset loader on every shared asset (all four formats) and on bad input."""

import numpy as np
import pytest

from conftest import ASSETS, require_shared, shared_assets
from gcdata.errors import AssetError
from gcdata.exchange import load_asset
from gcdata.normalize import normalization_matrix, random_rotation
from gcdata.seeding import asset_rng


@pytest.mark.parametrize("entry", shared_assets(), ids=lambda e: e["id"])
def test_shared_asset_loads_with_its_counts(entry):
    require_shared()
    a = load_asset(ASSETS / entry["path"], entry["id"])
    assert a.face_count == entry["faces"]
    v, f, _ = a.merged()
    assert np.isfinite(v).all() and f.max() < len(v)
    if entry.get("textured"):
        assert any(p.material.texture is not None and p.uv is not None for p in a.parts)
        for p in a.parts:
            if p.uv is not None:
                assert p.uv.shape == (len(p.vertices), 2)
    if entry.get("vertex_colors"):
        assert all(p.vertex_colors is not None for p in a.parts)


def test_normalisation_centres_scales_and_records():
    require_shared()
    a = load_asset(ASSETS / "garments_usd/male_casualsuit03.usdz")
    rot, angles = random_rotation(asset_rng(0, "x", "rotation"), 5.0)
    assert all(abs(t) <= 5.0 for t in angles)
    m, rec = normalization_matrix(a, 1.0, "+z", None)
    v, f, _ = a.transformed(m).merged()
    lo, hi = v.min(0), v.max(0)
    assert np.allclose((lo + hi) / 2, 0, atol=1e-9) and (hi - lo).max() == pytest.approx(1.0)
    assert np.allclose(np.array(rec["matrix"]), m)
    # Y up: a standing outfit is tallest along Y
    assert np.argmax(hi - lo) == 1


def test_usd_up_axis_and_units(tmp_path):
    """A Z-up, centimetre USDA stage loads Y-up; the conversion is in to_y_up (file coords are kept)."""
    from pxr import Usd, UsdGeom

    path = tmp_path / "zup.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    mesh = UsdGeom.Mesh.Define(stage, "/garment")
    mesh.GetPointsAttr().Set([(0, 0, 0), (10, 0, 0), (10, 0, 100), (0, 0, 100)])  # 1 m tall along file +Z
    mesh.GetFaceVertexCountsAttr().Set([4])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3])
    stage.Save()
    a = load_asset(path)
    v, f, _ = a.merged()
    assert f.shape == (2, 3)
    up = (v @ a.to_y_up[:3, :3].T)
    assert np.ptp(up[:, 1]) == pytest.approx(1.0)  # 100 cm along Z -> 1 m along Y
    assert a.meters_per_unit == pytest.approx(0.01)


def test_obj_missing_texture_warns_and_uses_kd(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl cloth\nKd 0.2 0.4 0.6\nmap_Kd gone.png\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl cloth\nf 1/1 2/2 3/3\n")
    a = load_asset(tmp_path / "m.obj")
    assert any("gone.png" in w and "not found" in w for w in a.warnings)
    assert np.allclose(a.parts[0].material.base_color, [0.2, 0.4, 0.6], atol=1 / 255)
    assert a.parts[0].material.texture is None


def test_obj_several_materials(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl body\nKd 1 0 0\nnewmtl sleeve\nKd 0 1 0\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
                                    "usemtl body\nf 1 2 3\nusemtl sleeve\nf 2 4 3\n")
    a = load_asset(tmp_path / "m.obj")
    names = sorted(p.material.name for p in a.parts)
    assert names == ["body", "sleeve"]


BAD = {
    "empty.obj": (b"", "empty file"),
    "nan.obj": (b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "NaN"),
    "nofaces.obj": (b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "without faces"),
    "truncated.glb": (b"glTF\x02\x00\x00\x00\xff\xff\x00\x00JSON", "truncated"),
    "garbage.ply": (b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nend_header\n\x00", ""),
    "mesh.stl": (b"solid x\nendsolid x\n", "unsupported format"),
    "broken.usdz": (b"PK\x03\x04 this is not a zip", ""),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_input_gives_one_line_error_naming_the_file(tmp_path, name):
    data, reason = BAD[name]
    p = tmp_path / name
    p.write_bytes(data)
    with pytest.raises(AssetError) as e:
        load_asset(p)
    msg = str(e.value)
    assert str(p) in msg and "\n" not in msg and reason in msg


def test_point_cloud_ply_is_rejected(tmp_path):
    import trimesh

    p = tmp_path / "cloud.ply"
    trimesh.PointCloud(np.random.default_rng(0).random((20, 3))).export(p)
    with pytest.raises(AssetError, match="point cloud without faces"):
        load_asset(p)


def test_missing_file():
    with pytest.raises(AssetError, match="file not found"):
        load_asset("/nonexistent/garment.obj")


def test_point_cloud_loader(tmp_path):
    import trimesh

    from gcdata.exchange import load_point_cloud

    pts = np.random.default_rng(1).random((50, 3))
    trimesh.PointCloud(pts).export(tmp_path / "c.ply")
    np.save(tmp_path / "c.npy", pts)
    np.savetxt(tmp_path / "c.xyz", pts)
    for name in ("c.ply", "c.npy", "c.xyz"):
        assert np.allclose(load_point_cloud(tmp_path / name), pts, atol=1e-6)
    bad = pts.copy()
    bad[3, 1] = np.nan
    np.save(tmp_path / "bad.npy", bad)
    with pytest.raises(AssetError, match="bad.npy: .*NaN"):
        load_point_cloud(tmp_path / "bad.npy")


_USDA_QUAD = """#usda 1.0
def Mesh "quad"
{
    int[] faceVertexCounts = [3, 3]
    int[] faceVertexIndices = [0, 1, 2, 0, 2, 3]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
}
"""


def test_usd_without_usd_core_fails_that_asset_naming_the_extra(tmp_path):
    """usd-core is the optional `usd` extra: without it (here: its import made to fail in a child process) a USD file
    fails alone, in one line naming the file and the extra, and the other assets of the batch render."""
    import subprocess
    import sys

    from gcdata.samples import write_samples

    (tmp_path / "in").mkdir()
    (tmp_path / "in" / "quad.usda").write_text(_USDA_QUAD)
    assert load_asset(tmp_path / "in" / "quad.usda").face_count == 2  # with usd-core (the test extra) it loads
    write_samples(tmp_path / "samples", names=["tshirt"])
    for f in (tmp_path / "samples" / "tshirt").iterdir():
        (tmp_path / "in" / f.name).write_bytes(f.read_bytes())
    code = ("import sys; sys.modules['pxr'] = None; from gcdata.cli import main; sys.exit(main(sys.argv[1:]))")
    r = subprocess.run([sys.executable, "-c", code, "render", str(tmp_path / "in"), str(tmp_path / "out"),
                        "--resolution", "32", "--spp", "1", "--trajectories", "zigzag"],
                       capture_output=True, text=True)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "1 rendered" in r.stdout and "1 failed" in r.stdout
    line = [x for x in r.stdout.splitlines() if "FAILED" in x]
    assert len(line) == 1 and "quad.usda" in line[0] and "pip install 'garmentcrafter-toolkit[usd]'" in line[0]
    assert "Traceback" not in r.stdout + r.stderr
    assert (tmp_path / "out" / "tshirt" / "meta.json").is_file()
    # stderr is a pipe here: progress as plain lines, no tqdm carriage returns or cursor moves
    assert "\r" not in r.stderr and "\x1b" not in r.stderr and "assets 2/2, units " in r.stderr, repr(r.stderr)
