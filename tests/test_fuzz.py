"""Fuzz suite: corrupt and odd inputs the tests make themselves, each with its expected outcome -- rendered right
(pixel for pixel like a plain twin of the same content) or failed with the file named. `pytest -s` prints every
case's outcome."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from conftest import ROOT

RES = 40


def _texture() -> np.ndarray:
    y, x = np.mgrid[0:32, 0:32]
    return np.stack([(x * 8) % 256, (y * 8) % 256, ((x // 4 + y // 4) % 2) * 200 + 30], -1).astype(np.uint8)


def _grid():
    """A bent 6x6 sheet with UVs: vertices, faces (1-based for OBJ), uvs."""
    u, v = np.meshgrid(np.linspace(0, 1, 6), np.linspace(0, 1, 6))
    verts = np.stack([u - 0.5, v - 0.5, 0.2 * np.sin(3 * u)], -1).reshape(-1, 3)
    faces = []
    for r in range(5):
        for c in range(5):
            a = r * 6 + c
            faces += [(a, a + 1, a + 7), (a, a + 7, a + 6)]
    return verts, np.array(faces), np.stack([u, v], -1).reshape(-1, 2)


def write_obj(folder: Path, name="garment", texture="tex.png", mtl_extra="", encoding="utf-8", newline="\n",
              bom=b"", write_texture=True, material="cloth", mtl_name=None, kd="0.8 0.6 0.4") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    v, f, uv = _grid()
    mtl_name = mtl_name or f"{name}.mtl"
    lines = [f"mtllib {mtl_name}"] + [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in v] + \
        [f"vt {a:.6f} {b:.6f}" for a, b in uv] + [f"usemtl {material}"] + \
        [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}" for a, b, c in f]
    (folder / f"{name}.obj").write_bytes(bom + newline.join(lines).encode(encoding) + newline.encode(encoding))
    mtl = f"newmtl {material}\nKd {kd}\n{mtl_extra}" + (f"map_Kd {texture}\n" if texture else "")
    (folder / mtl_name).write_bytes(bom + mtl.replace("\n", newline).encode(encoding))
    if write_texture and texture and "://" not in texture:
        p = folder / texture
        p.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(_texture()).save(p)
    return folder / f"{name}.obj"


def render(path: Path, root: Path | None = None, policy: str = "lenient"):
    """The asset as the renderer sees it (loaded, normalised, no random rotation), one view, a fixed seed."""
    from gcdata.camera import Intrinsics, orbit_camera
    from gcdata.exchange import load_asset
    from gcdata.normalize import normalization_matrix
    from gcdata.render.scene import RenderSettings, SceneRenderer
    from gcdata.render.variant import choose_variant

    choose_variant()
    a = load_asset(path, None, root, policy)
    m, _ = normalization_matrix(a)
    r = SceneRenderer(a.transformed(m), RenderSettings(spp=4))
    return r.render_rgba(orbit_camera(Intrinsics.from_fov(40, RES), 20.0, 10.0, 2.0), seed=7), a


OUTCOMES: list[tuple[str, str]] = []


def like_twin(case: Path, twin: Path, root=None, warn: str | None = None, tol: float = 1e-5):
    img, a = render(case, root)
    ref, _ = render(twin)
    diff = float(np.abs(img - ref).max())
    assert diff < tol, f"{case}: differs from its plain twin by {diff}"
    if warn is None:
        assert not a.warnings, a.warnings
    else:
        assert any(warn in w for w in a.warnings), a.warnings
    return f"rendered like its twin (max diff {diff:.1e})" + (f"; warning: {a.warnings[0]}" if warn else "")


def fails(path: Path, reason: str, named: Path | None = None, root=None, policy="lenient"):
    from gcdata.errors import AssetError

    with pytest.raises(AssetError) as e:
        render(path, root, policy)
    msg = str(e.value)
    assert "\n" not in msg and str(named or path) in msg and reason in msg, msg
    return f"failed: {msg}"


def _twin(tmp: Path, **kw) -> Path:
    return write_obj(tmp / "twin", **kw)


def _no_texture_twin(tmp: Path) -> Path:
    return write_obj(tmp / "twin_plain", texture="")


def _png_mode(img: np.ndarray, mode: str) -> Image.Image:
    im = Image.fromarray(img)
    if mode == "I;16":  # 16-bit grey whose 8-bit reduction is exactly the grey twin
        g = np.asarray(im.convert("L")).astype(np.uint16) * 257
        return Image.fromarray(g)
    return im.convert(mode)


# -- OBJ / MTL / textures ------------------------------------------------------------------------------------------
def case_obj_cp1252(tmp):
    write_obj(tmp / "c", texture="tëxture.png", material="wäsche", encoding="cp1252")
    return like_twin(tmp / "c/garment.obj", _twin(tmp))


def case_obj_cp1252_name_on_disk_in_cp1252(tmp):
    p = write_obj(tmp / "c", texture="tëx.png", encoding="cp1252", write_texture=False)
    raw = os.path.join(os.fsencode(str(tmp / "c")), "tëx.png".encode("cp1252"))
    Image.fromarray(_texture()).save(os.fsdecode(raw), format="PNG")
    return like_twin(p, _twin(tmp))


def case_obj_utf16_bom(tmp):
    return like_twin(write_obj(tmp / "c", encoding="utf-16-le", bom=b"\xff\xfe"), _twin(tmp))


def case_obj_utf8_bom_crlf(tmp):
    return like_twin(write_obj(tmp / "c", bom=b"\xef\xbb\xbf", newline="\r\n"), _twin(tmp))


def case_obj_utf8_names(tmp):
    return like_twin(write_obj(tmp / "c", texture="布料.png", material="棉布"), _twin(tmp))


def case_map_kd_options(tmp):
    p = write_obj(tmp / "c", texture="-s 1 1 1 -bm 1 tex.png", write_texture=False)
    Image.fromarray(_texture()).save(tmp / "c/tex.png")
    return like_twin(p, _twin(tmp))


def case_texture_in_sibling_folder_inside_root(tmp):
    p = write_obj(tmp / "root/garments/a", texture="../../textures/tex.png", write_texture=False)
    (tmp / "root/textures").mkdir(parents=True)
    Image.fromarray(_texture()).save(tmp / "root/textures/tex.png")
    return like_twin(p, _twin(tmp), root=tmp / "root")


def _texture_mode_case(mode: str, fmt: str = "PNG", transparency: bool = False):
    """The texture stored in another mode / format; the twin holds the same pixels as plain 8-bit RGB PNG."""
    def case(tmp):
        from gcdata.exchange.textures import image_to_rgb8

        src = _texture()
        name = f"tex.{fmt.lower()}"
        p = write_obj(tmp / "c", texture=name, write_texture=False)
        im = _png_mode(src, mode)
        im.save(tmp / "c" / name, format=fmt, **({"transparency": 0} if transparency else {}))
        if mode == "I;16":
            expect = np.repeat(np.asarray(Image.fromarray(src).convert("L"))[..., None], 3, -1)
        else:
            with Image.open(tmp / "c" / name) as back:
                expect = image_to_rgb8(back)
        if mode in ("L", "LA", "I;16", "1"):  # grey textures really are grey
            assert np.all(expect[..., 0] == expect[..., 1])
        t = write_obj(tmp / "twin", write_texture=False)
        Image.fromarray(expect).save(tmp / "twin/tex.png")
        return like_twin(p, t)
    return case


def case_texture_missing(tmp):
    p = write_obj(tmp / "c", texture="gone.png", write_texture=False)
    return like_twin(p, _no_texture_twin(tmp), warn="gone.png: texture file not found")


def case_texture_missing_strict(tmp):
    p = write_obj(tmp / "c", texture="gone.png", write_texture=False)
    return fails(p, "texture_policy: strict", named=tmp / "c/gone.png", policy="strict")


def case_texture_corrupt(tmp):
    p = write_obj(tmp / "c", texture="tex.png", write_texture=False)
    (tmp / "c/tex.png").write_bytes(os.urandom(300))
    return like_twin(p, _no_texture_twin(tmp), warn="tex.png: not an image")


def case_texture_truncated(tmp):
    p = write_obj(tmp / "c")
    data = (tmp / "c/tex.png").read_bytes()
    (tmp / "c/tex.png").write_bytes(data[: len(data) // 2])
    out = like_twin(p, _no_texture_twin(tmp), warn="tex.png: unreadable image")
    img, a = render(p)
    assert "garment.obj" not in a.warnings[0].split(":")[0]  # the texture is blamed, not the OBJ
    return out


def case_texture_outside_root(tmp):
    p = write_obj(tmp / "root/a", texture="../../secret.png", write_texture=False)
    Image.fromarray(_texture()).save(tmp / "secret.png")
    return like_twin(p, _no_texture_twin(tmp), root=tmp / "root", warn="outside the input folder")


def case_texture_url(tmp):
    p = write_obj(tmp / "c", texture="https://example.com/tex.png")
    return like_twin(p, _no_texture_twin(tmp), warn="a URL")


def case_texture_bomb(tmp):
    p = write_obj(tmp / "c", texture="tex.png", write_texture=False)
    # a valid 40000x40000 greyscale PNG of a few kilobytes: IHDR, one zlib stream of zero rows, IEND
    w = h = 40000
    raw = zlib.compress(b"\x00" * (w + 1) * 64, 9)  # not all rows: the header alone must refuse it

    def chunk(t, d):
        return len(d).to_bytes(4, "big") + t + d + zlib.crc32(t + d).to_bytes(4, "big")

    ihdr = w.to_bytes(4, "big") + h.to_bytes(4, "big") + bytes([8, 0, 0, 0, 0])
    (tmp / "c/tex.png").write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", raw) + chunk(b"IEND", b""))
    return like_twin(p, _no_texture_twin(tmp), warn="decompression bomb")


def case_missing_mtl(tmp):
    from gcdata.asset import DEFAULT_BASE_COLOR

    p = write_obj(tmp / "c")
    (tmp / "c/garment.mtl").unlink()
    img, a = render(p)
    assert any("garment.mtl: material library file not found" in w for w in a.warnings), a.warnings
    assert all(np.allclose(part.material.base_color, DEFAULT_BASE_COLOR) and part.material.texture is None
               for part in a.parts)
    return f"rendered in the default colour; warning: {a.warnings[0]}"


def case_no_material_at_all(tmp):
    """An OBJ without mtllib and a PLY without colours get the same documented default colour."""
    from gcdata.asset import DEFAULT_BASE_COLOR

    v, f, _ = _grid()
    (tmp / "c").mkdir()
    (tmp / "c/plain.obj").write_text("".join(f"v {a} {b} {c}\n" for a, b, c in v) +
                                     "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f))
    ply = _ply(tmp, "plain.ply", colors=False)
    colours = []
    for p in (tmp / "c/plain.obj", ply):
        _, a = render(p)
        colours += [part.material.base_color for part in a.parts if part.vertex_colors is None]
    assert colours and all(np.allclose(c, DEFAULT_BASE_COLOR) for c in colours), colours
    return f"both in the default colour {DEFAULT_BASE_COLOR}"


def case_garbage_mtl(tmp):
    p = write_obj(tmp / "c")
    (tmp / "c/garment.mtl").write_bytes(os.urandom(500))
    img, a = render(p)
    assert any("garment.mtl: material library defines no material" in w for w in a.warnings), a.warnings
    assert all(part.material.texture is None for part in a.parts)
    return f"rendered untextured; warning: {a.warnings[0]}"


def case_texture_shared_by_many_materials(tmp):
    p = write_obj(tmp / "c", texture="gone.png", write_texture=False,
                  mtl_extra="".join(f"newmtl m{i}\nmap_Kd gone.png\n" for i in range(12)) + "newmtl cloth\n")
    img, a = render(p)
    assert sum("gone.png" in w for w in a.warnings) == 1, a.warnings  # once per file, not per material
    return f"one warning for 13 materials: {a.warnings[0]}"


def _obj_text(tmp, text: str) -> Path:
    (tmp / "c").mkdir(parents=True, exist_ok=True)
    (tmp / "c/bad.obj").write_text(text)
    return tmp / "c/bad.obj"


def case_obj_face_index_zero(tmp):
    return fails(_obj_text(tmp, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"), "face index 0")


def case_obj_index_out_of_range(tmp):
    return fails(_obj_text(tmp, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99\n"), "cannot parse OBJ")


def case_obj_nan(tmp):
    return fails(_obj_text(tmp, "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"), "NaN")


def case_obj_zero_area(tmp):
    return fails(_obj_text(tmp, "v 0 0 0\nv 1 1 1\nv 2 2 2\nv 0 0 1\nf 1 2 3\nf 1 1 4\n"), "zero area")


def case_obj_no_faces(tmp):
    return fails(_obj_text(tmp, "v 0 0 0\nv 1 0 0\nv 0 1 0\n"), "point cloud without faces")


def case_obj_empty(tmp):
    return fails(_obj_text(tmp, ""), "empty file")


def case_obj_binary_garbage(tmp):
    (tmp / "c").mkdir(parents=True)
    (tmp / "c/junk.obj").write_bytes(os.urandom(2000))
    from gcdata.errors import AssetError

    with pytest.raises(AssetError) as e:
        render(tmp / "c/junk.obj")
    assert str(tmp / "c/junk.obj") in str(e.value)
    return f"failed: {e.value}"


# -- glTF / GLB ----------------------------------------------------------------------------------------------------
def _glb(tmp) -> Path:
    from gcdata.asset import Material, MeshPart
    from gcdata.exchange.gltf import write_glb

    v, f, uv = _grid()
    return write_glb([MeshPart("cloth", v, f, Material("cloth", np.ones(3), _texture()), uv)], tmp / "g" / "garment.glb")


def case_glb_round_trip(tmp):
    # positions: float32 in the GLB, six decimals in the OBJ twin
    return like_twin(_glb(tmp), _twin(tmp, kd="1 1 1"), tol=1e-3)


def case_glb_truncated(tmp):
    p = _glb(tmp)
    p.write_bytes(p.read_bytes()[:300])
    return fails(p, "garment.glb")


def case_glb_requires_draco(tmp):
    p = _glb(tmp)
    data = bytearray(p.read_bytes())
    n = int.from_bytes(data[12:16], "little")
    js = json.loads(data[20:20 + n])
    js["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    js["extensionsUsed"] = ["KHR_draco_mesh_compression"]
    new = json.dumps(js).encode()
    new += b" " * (-len(new) % 4)
    rest = data[20 + n:]
    out = data[:12] + len(new).to_bytes(4, "little") + b"JSON" + new + rest
    out[8:12] = len(out).to_bytes(4, "little")
    p.write_bytes(bytes(out))
    return fails(p, "KHR_draco_mesh_compression")


def case_gltf_texture_outside_root(tmp):
    import trimesh

    v, f, uv = _grid()
    (tmp / "root/g").mkdir(parents=True)
    Image.fromarray(_texture()).save(tmp / "outside.png")
    mat = trimesh.visual.material.PBRMaterial(name="cloth", baseColorTexture=Image.fromarray(_texture()))
    m = trimesh.Trimesh(v, f - 0, visual=trimesh.visual.TextureVisuals(uv=uv, material=mat), process=False)
    files = m.export(file_type="gltf")
    gltf = json.loads(files["model.gltf"])
    for name, data in files.items():
        if name != "model.gltf" and not name.endswith(".png"):
            (tmp / "root/g" / name).write_bytes(data)
    gltf["images"] = [{"uri": "../../outside.png"}]
    (tmp / "root/g/model.gltf").write_text(json.dumps(gltf))
    img, a = render(tmp / "root/g/model.gltf", root=tmp / "root")
    assert any("outside.png" in w and "outside the input folder" in w for w in a.warnings), a.warnings
    return f"rendered untextured; warning: {a.warnings[0]}"


def case_glb_garbage(tmp):
    (tmp / "g").mkdir()
    (tmp / "g/x.glb").write_bytes(b"glTF" + os.urandom(100))
    return fails(tmp / "g/x.glb", "x.glb")


# -- PLY -----------------------------------------------------------------------------------------------------------
def _ply(tmp, name, encoding="binary", colors=True) -> Path:
    import trimesh

    v, f, _ = _grid()
    vc = np.tile([200, 120, 40, 255], (len(v), 1)).astype(np.uint8) if colors else None
    (tmp / "p").mkdir(exist_ok=True)
    p = tmp / "p" / name
    p.write_bytes(trimesh.Trimesh(v, f, vertex_colors=vc, process=False).export(file_type="ply", encoding=encoding))
    return p


def case_ply_ascii_like_binary(tmp):
    return like_twin(_ply(tmp, "a.ply", "ascii"), _ply(tmp, "b.ply", "binary"))


def case_ply_truncated(tmp):
    p = _ply(tmp, "t.ply")
    p.write_bytes(p.read_bytes()[:-200])
    return fails(p, "t.ply")


def case_ply_points_only(tmp):
    import trimesh

    (tmp / "p").mkdir()
    trimesh.PointCloud(np.random.default_rng(0).random((30, 3))).export(tmp / "p/pc.ply")
    return fails(tmp / "p/pc.ply", "point cloud without faces")


def case_ply_nan(tmp):
    (tmp / "p").mkdir()
    (tmp / "p/n.ply").write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                 "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                                 "0 0 0\nnan 1 0\n0 1 0\n3 0 1 2\n")
    return fails(tmp / "p/n.ply", "NaN")


def _ply_text(xyz, rgb=None, rgb_type="uchar", faces=None) -> str:
    """An ASCII PLY with float x, y, z and optional red, green, blue of ``rgb_type`` (and triangles)."""
    head = ["ply", "format ascii 1.0", f"element vertex {len(xyz)}", "property float x", "property float y",
            "property float z"]
    if rgb is not None:
        head += [f"property {rgb_type} {c}" for c in ("red", "green", "blue")]
    if faces is not None:
        head += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
    fmt = (lambda c: f"{int(c)}") if rgb_type == "uchar" else (lambda c: f"{c:.9g}")
    rows = [" ".join([f"{x:.9g}" for x in p] + ([fmt(c) for c in rgb[i]] if rgb is not None else []))
            for i, p in enumerate(xyz)]
    rows += [f"3 {a} {b} {c}" for a, b, c in (faces if faces is not None else [])]
    return "\n".join(head + ["end_header"] + rows) + "\n"


def case_ply_float_colours_like_uchar(tmp):
    """A mesh whose vertex colours are floats in [0, 1] renders like its uchar twin (k / 255 and k)."""
    v, f, _ = _grid()
    k = np.tile([200, 120, 40], (len(v), 1))
    (tmp / "p").mkdir()
    (tmp / "p/float.ply").write_text(_ply_text(v, k / 255.0, "float", f))
    (tmp / "p/uchar.ply").write_text(_ply_text(v, k, "uchar", f))
    return like_twin(tmp / "p/float.ply", tmp / "p/uchar.ply")


# -- USD -----------------------------------------------------------------------------------------------------------
def _usda(tmp, name, up="Y", mpu=1.0, texture=None) -> Path:
    from pxr import Sdf, Usd, UsdGeom, UsdShade

    v, f, uv = _grid()
    p = tmp / "u" / name
    p.parent.mkdir(exist_ok=True)
    stage = Usd.Stage.CreateNew(str(p))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if up == "Z" else UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, mpu)
    pts = v / mpu
    if up == "Z":  # the same garment, stored Z-up
        pts = np.stack([pts[:, 0], -pts[:, 2], pts[:, 1]], 1)
    mesh = UsdGeom.Mesh.Define(stage, "/g")
    mesh.GetPointsAttr().Set([tuple(map(float, x)) for x in pts])
    mesh.GetFaceVertexCountsAttr().Set([3] * len(f))
    mesh.GetFaceVertexIndicesAttr().Set([int(i) for i in f.reshape(-1)])
    if texture:
        st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
        st.Set([tuple(map(float, x)) for x in uv])
        mat = UsdShade.Material.Define(stage, "/mat")
        sh = UsdShade.Shader.Define(stage, "/mat/pbr")
        sh.CreateIdAttr("UsdPreviewSurface")
        tex = UsdShade.Shader.Define(stage, "/mat/tex")
        tex.CreateIdAttr("UsdUVTexture")
        tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(texture)
        out = tex.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
        sh.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(out)
        mat.CreateSurfaceOutput().ConnectToSource(sh.ConnectableAPI(), "surface")
        UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(mat)
    stage.Save()
    return p


def case_usd_zup_centimetres_like_yup_metres(tmp):
    return like_twin(_usda(tmp, "z.usda", "Z", 0.01), _usda(tmp, "y.usda"))


def case_usd_texture_outside_root(tmp):
    Image.fromarray(_texture()).save(tmp / "outside.png")
    p = _usda(tmp, "t.usda", texture="../outside.png")
    img, a = render(p, root=tmp / "u")
    assert any("outside" in w for w in a.warnings), a.warnings
    return f"rendered untextured; warning: {a.warnings[0]}"


def case_usd_no_mesh(tmp):
    from pxr import Usd, UsdGeom

    (tmp / "u").mkdir()
    stage = Usd.Stage.CreateNew(str(tmp / "u/empty.usda"))
    UsdGeom.Xform.Define(stage, "/nothing")
    stage.Save()
    return fails(tmp / "u/empty.usda", "empty mesh")


def case_usdz_corrupt(tmp):
    (tmp / "u").mkdir()
    (tmp / "u/b.usdz").write_bytes(b"PK\x03\x04" + os.urandom(64))
    return fails(tmp / "u/b.usdz", "b.usdz")


CASES = {name[5:]: fn for name, fn in sorted(globals().items()) if name.startswith("case_")}
CASES.update({f"texture_{m.replace(';', '')}{'_transparent' if t else ''}_{f.lower()}": _texture_mode_case(m, f, t)
              for m, f, t in [("I;16", "PNG", False), ("L", "PNG", False), ("LA", "PNG", False), ("RGBA", "PNG", False),
                              ("P", "PNG", False), ("P", "PNG", True), ("1", "PNG", False), ("RGB", "JPEG", False),
                              ("CMYK", "JPEG", False), ("RGB", "BMP", False), ("RGB", "TIFF", False)]})


@pytest.mark.parametrize("name", sorted(CASES))
def test_input_case(tmp_path, name):
    outcome = CASES[name](tmp_path)
    print(f"[fuzz] {name}: {outcome}")


# -- damaged renders and pairs, unwritable outputs -----------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """One garment rendered at 40 px and simulated, to damage copies of."""
    from gcdata.render import load_render_config, render_dataset
    from gcdata.simulate import load_simulate_config, simulate_dataset

    root = tmp_path_factory.mktemp("tiny")
    write_obj(root / "in" / "sheet")
    s = render_dataset([root / "in"], root / "render", load_render_config(None, {"resolution": RES, "spp": 2,
                                                                                  "random_views": 1}), False)
    assert s.ok, s.text()
    s = simulate_dataset(root / "render", root / "pairs", load_simulate_config(None, {"report_samples": 0,
                                                                                     "random_views": 1}), False)
    assert s.ok, s.text()
    return root


def _damaged_render(tiny, tmp, damage) -> tuple:
    from gcdata.simulate import load_simulate_config, simulate_dataset

    shutil.copytree(tiny / "render", tmp / "render")
    target = damage(tmp / "render" / "sheet")
    s = simulate_dataset(tmp / "render", tmp / "pairs", load_simulate_config(None, {"report_samples": 1000,
                                                                                   "random_views": 1}), False)
    return s, target


def _nan_depth(a: Path) -> Path:
    from gcdata.imageio import read_exr_channel, write_exr

    p = a / "depth/zigzag_002.exr"
    d = read_exr_channel(p, "Z")
    d[5, 5] = np.nan
    write_exr(p, {"Z": d})
    return p


def _unlink(p: Path) -> Path:
    p.unlink()
    return p


def _write(p: Path, data: bytes) -> Path:
    p.write_bytes(data)
    return p


DAMAGE = {
    "depth_with_nan": (_nan_depth, "NaN"),
    "mask_missing": (lambda a: _unlink(a / "mask/zigzag_003.png"), "file not found"),
    "rgb_corrupt": (lambda a: _write(a / "rgb/zigzag_001.png", b"\x89PNG junk"), "not a readable image"),
    "cameras_garbage": (lambda a: _write(a / "cameras.json", b"{not json"), "not valid JSON"),
    "meta_truncated": (lambda a: _write(a / "meta.json", (a / "meta.json").read_bytes()[:40]), "not valid JSON"),
    "mesh_missing": (lambda a: _unlink(a / "mesh.glb"), None),
}


@pytest.mark.parametrize("name", sorted(DAMAGE))
def test_damaged_render(tiny, tmp_path, name):
    damage, reason = DAMAGE[name]
    s, target = _damaged_render(tiny, tmp_path, damage)
    if reason is None:  # no ground-truth mesh: the pairs are made; the missing report is a named warning
        assert s.ok and any("mesh.glb" in w for ws in s.warnings.values() for w in ws), s.text()
        outcome = f"simulated; warning: {next(iter(s.warnings.values()))[0]}"
    else:
        assert not s.ok and str(target) in s.failed["sheet"] and reason in s.failed["sheet"], s.text()
        outcome = f"failed: {s.failed['sheet']}"
    print(f"[fuzz] damaged render {name}: {outcome}")


def test_damaged_pairs(tiny, tmp_path):
    from gcdata.dataset import PairDataset
    from gcdata.errors import ImageReadError, LayoutError

    shutil.copytree(tiny / "pairs", tmp_path / "pairs")
    ds = PairDataset(tmp_path / "pairs")
    bad = tmp_path / "pairs" / ds.lines[2]["warped_rgb"]
    bad.write_bytes(bad.read_bytes()[:50])
    ds[1]
    with pytest.raises(ImageReadError, match=str(bad)):
        ds[2]
    print(f"[fuzz] damaged pair image: failed naming {bad.name}")
    first = (tmp_path / "pairs/index.jsonl").read_text().splitlines()[0]
    (tmp_path / "pairs/index.jsonl").write_text(first + '\n{broken\n')
    with pytest.raises(LayoutError, match="index.jsonl: line 2"):
        PairDataset(tmp_path / "pairs")
    print("[fuzz] damaged pairs index: failed naming index.jsonl line 2")


def test_unwritable_outputs(tiny, tmp_path):
    """An output under a regular file: one line naming it, exit 2. A write that fails mid-batch (a file-size limit
    standing in for a full disk): the assets that could not be written fail by name, the summary is printed,
    exit 1, nothing half-written."""
    blocker = tmp_path / "file"
    blocker.write_text("x")
    cli = [sys.executable, "-m", "gcdata.cli"]
    r = subprocess.run(cli + ["render", str(tiny / "in"), str(blocker / "out"), "--resolution", "16", "--quiet"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and str(blocker / "out") in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r2 = subprocess.run(cli + ["simulate", str(tiny / "render"), str(blocker / "pairs"), "--quiet"],
                        capture_output=True, text=True, cwd=ROOT)
    assert r2.returncode == 2 and str(blocker / "pairs") in r2.stderr and "Traceback" not in r2.stderr, r2.stderr
    print(f"[fuzz] output under a file: {r.stderr.strip()}")
    # a full disk: every write past 60 kB fails (EFBIG) in this process
    for i in range(3):
        write_obj(tmp_path / "many" / f"g{i}", name=f"g{i}")
    code = ("import resource, signal, sys; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); "
            "resource.setrlimit(resource.RLIMIT_FSIZE, (60_000, 60_000)); from gcdata.cli import main; "
            f"sys.exit(main(['render', {str(tmp_path / 'many')!r}, {str(tmp_path / 'full')!r}, '--resolution', '200', "
            "'--spp', '1', '--quiet']))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 1 and "3 failed" in r.stdout and "cannot write" in r.stdout, r.stdout + r.stderr
    assert "Traceback" not in r.stdout + r.stderr
    assert not list((tmp_path / "full").glob("*/meta.json"))
    assert not [p for p in (tmp_path / "full").rglob(".*") if p.is_file()], "temporary files left behind"
    print(f"[fuzz] disk full: {r.stdout.strip().splitlines()[-1]}")


def test_files_follow_the_umask(tmp_path):
    """Outputs are readable by the group and others as the umask allows (not mkstemp's owner-only 0600)."""
    code = ("import os, sys; os.umask(int(sys.argv[2], 8)); import numpy as np; from gcdata.imageio import write_png, "
            "write_exr; write_png(sys.argv[1] + '/a.png', np.zeros((4, 4), np.uint8)); "
            "write_exr(sys.argv[1] + '/b.exr', {'Z': np.zeros((4, 4), np.float32)})")
    for umask, mode in (("022", 0o644), ("002", 0o664), ("077", 0o600)):
        d = tmp_path / umask
        d.mkdir()
        subprocess.run([sys.executable, "-c", code, str(d), umask], check=True, cwd=ROOT)
        for f in ("a.png", "b.exr"):
            assert (d / f).stat().st_mode & 0o777 == mode, (umask, f, oct((d / f).stat().st_mode))
    print("[fuzz] umask 022/002/077 -> files 644/664/600")


# -- confinement: paths from dataset files, run names --------------------------------------------------------------
def _cameras_rgb(a: Path, rel: str, view: int = 1) -> Path:
    p = a / "cameras.json"
    doc = json.loads(p.read_text())
    doc["views"][view]["files"]["rgb"] = rel
    p.write_text(json.dumps(doc))
    return p


def _outside_png(a: Path) -> Path:
    out = a.parents[1] / "outside.png"
    shutil.copy(a / "rgb/zigzag_001.png", out)
    return out


def _symlinked_rgb(a: Path) -> Path:
    target = _outside_png(a)
    (a / "rgb/zigzag_001.png").unlink()
    (a / "rgb/zigzag_001.png").symlink_to(target)
    return a / "cameras.json"


CAMERAS_OUTSIDE = {
    "dotdot": lambda a: (_outside_png(a), _cameras_rgb(a, "../../outside.png"))[1],
    "absolute": lambda a: _cameras_rgb(a, str(_outside_png(a))),
    "symlink_out": _symlinked_rgb,
}


@pytest.mark.parametrize("name", sorted(CAMERAS_OUTSIDE))
def test_cameras_paths_stay_in_the_asset(tiny, tmp_path, name):
    """A cameras.json file path that leaves the asset folder: simulate fails that asset naming the file and the
    path, and links nothing from outside into the pairs."""
    s, cams = _damaged_render(tiny, tmp_path, CAMERAS_OUTSIDE[name])
    assert not s.ok and str(cams) in s.failed["sheet"] and "leaves" in s.failed["sheet"], s.text()
    assert not list((tmp_path / "pairs").rglob("*.png"))
    print(f"[fuzz] cameras.json path {name}: {s.failed['sheet']}")


def test_index_paths_stay_in_the_pairs_folder(tiny, tmp_path):
    """index.jsonl paths (``..``, absolute, a pose.json outside) are refused by PairDataset, naming the file and key."""
    from gcdata.dataset import PairDataset
    from gcdata.errors import OutsideRootError

    shutil.copytree(tiny / "pairs", tmp_path / "pairs")
    secret = tmp_path / "secret.png"
    shutil.copy(tmp_path / "pairs" / PairDataset(tmp_path / "pairs").lines[0]["warped_rgb"], secret)
    lines = [json.loads(l) for l in (tmp_path / "pairs/index.jsonl").read_text().splitlines()]
    cases = {"warped_rgb": "../secret.png", "target_depth": str(secret), "anchor_rgb": "../../" * 8 + "etc/passwd"}
    for key, bad in cases.items():
        changed = [dict(l) for l in lines]
        changed[0][key] = bad
        (tmp_path / "pairs/index.jsonl").write_text("".join(json.dumps(l) + "\n" for l in changed))
        with pytest.raises(OutsideRootError, match=f"index.jsonl: {key}: .*leaves") as e:
            PairDataset(tmp_path / "pairs")[0]
        print(f"[fuzz] index.jsonl {key} = {bad[:30]}: {e.value}")
    old = [{k: v for k, v in l.items() if k != "K"} for l in lines]  # a pre-camera index: the pose from pose.json
    old[0]["pose"] = "../secret.json"
    (tmp_path / "secret.json").write_text(json.dumps({"R": [[1, 0, 0]] * 3}))
    (tmp_path / "pairs/index.jsonl").write_text("".join(json.dumps(l) + "\n" for l in old))
    with pytest.raises(OutsideRootError, match="index.jsonl: pose: '../secret.json' leaves"):
        PairDataset(tmp_path / "pairs")[0]
    print("[fuzz] index.jsonl pose = ../secret.json: refused")


def test_eval_data_with_cameras_outside(tmp_path):
    """`gceval run --data`: a protocol render whose cameras.json names a file outside the asset fails by name."""
    from gceval.config import ProtocolConfig, load_eval_config
    from gceval.run import run_eval
    from gcdata.render import load_render_config, render_dataset

    write_obj(tmp_path / "in" / "sheet")
    proto = {"resolution": 16, "spp": 1}
    rcfg = load_render_config(None, ProtocolConfig(**proto).render_settings())
    assert render_dataset([tmp_path / "in"], tmp_path / "gt", rcfg, False).ok
    shutil.copy(tmp_path / "gt/sheet/rgb/eval12_000.png", tmp_path / "outside.png")
    cams = _cameras_rgb(tmp_path / "gt" / "sheet", "../../outside.png", view=0)
    cfg = load_eval_config(None, {"method": "mirror", "data": str(tmp_path / "gt"), "out": str(tmp_path / "res"),
                                  **{f"protocol.{k}": v for k, v in proto.items()}})
    s, doc = run_eval(cfg, show_progress=False)
    assert not s.ok and str(cams) in s.failed["sheet"] and "leaves" in s.failed["sheet"], s.text()
    assert not (tmp_path / "res/mirror/sheet/points.ply").exists()
    print(f"[fuzz] gceval --data, cameras.json outside: {s.failed['sheet']}")


RUN_NAMES = ["../../x", "..", ".", "a/b", "/tmp/abs", ".hidden", "ground_truth", "samples"]


@pytest.mark.parametrize("name", RUN_NAMES)
def test_run_name_stays_in_out(tmp_path, capsys, name):
    """`gceval run --name NAME`: one line naming the key, exit 2, nothing written anywhere."""
    from gceval.cli import main

    out = tmp_path / "a" / "b" / "out"
    rc = main(["run", "--method", "mirror", "--name", name, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "key 'name'" in err and len(err.strip().splitlines()) == 1, err
    assert [p for p in tmp_path.rglob("*")] == [], "something was written"
    print(f"[fuzz] gceval run --name {name!r}: {err.strip()}")


def test_derived_run_name_stays_in_out(tmp_path):
    """A run name derived from the options (a completer spec holding ``/``) is checked the same way."""
    from gcdata.errors import OutsideRootError
    from gceval.config import load_eval_config
    from gceval.run import run_eval

    from gcdata.errors import ConfigError
    from gceval.run import run_folder

    cfg = load_eval_config(None, {"method": "ours", "options.image_completer": "../../../x", "out": str(tmp_path / "o")})
    with pytest.raises(OutsideRootError, match="key 'name'.*path separator"):
        run_folder(cfg)
    with pytest.raises(ConfigError):  # run_eval names the unknown completer first; either way nothing is written
        run_eval(cfg, show_progress=False)
    assert not (tmp_path / "o").exists()
    print("[fuzz] derived run name with ../: refused")


def test_render_into_a_folder_inside_the_input(tmp_path):
    """The output inside the input is left out of the input scan: a second run finds the same assets (not its own
    mesh.glb); the output equal to the input, or the input inside the output, is refused by name."""
    from gcdata.errors import OutputError
    from gcdata.render import load_render_config, render_dataset

    write_obj(tmp_path / "assets" / "sheet")
    cfg = load_render_config(None, {"resolution": 16, "spp": 1, "random_views": 0, "trajectories": ["zigzag"],
                                    "zigzag_step_deg": 180})
    for run in range(2):
        s = render_dataset([tmp_path / "assets"], tmp_path / "assets" / "out", cfg, False)
        assert s.ok and sorted(s.done + s.skipped) == ["sheet"], s.text()
    for out, inp in ((tmp_path / "assets", tmp_path / "assets"), (tmp_path, tmp_path / "assets")):
        with pytest.raises(OutputError, match="write into another folder") as e:
            render_dataset([inp], out, cfg, False)
        print(f"[fuzz] render {inp.name} -> {out.name}: {e.value}")
    print("[fuzz] render into assets/out twice: the same one asset both times")


# -- configs: hostile YAML and values ------------------------------------------------------------------------------
BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 9)}]\n" for i in range(8)) + "seed: *i\n"

YAML_CASES = {
    "alias_bomb": (BOMB, "aliases"),
    "document_list": ("- 1\n- 2\n", "the document is a list"),
    "document_scalar": ("42\n", "the document is a single value"),
    "document_string": ("just words\n", "the document is a string"),
    "integer_key": ("1: 2\n", "is not a name"),
    "chamfer_samples_zero": ("protocol:\n  chamfer_samples: 0\n", "key 'protocol.chamfer_samples': must be >= 1"),
    "fscore_threshold_nan": ("protocol:\n  fscore_threshold: .nan\n", "'protocol.fscore_threshold': must be a finite"),
    "fscore_threshold_negative": ("protocol:\n  fscore_threshold: -0.1\n", "'protocol.fscore_threshold': must be > 0"),
    "method_timeout_inf": ("method_timeout_s: .inf\n", "key 'method_timeout_s': must be a finite"),
    "method_timeout_zero": ("method_timeout_s: 0\n", "key 'method_timeout_s': must be > 0"),
    "fov_zero": ("protocol:\n  fov_deg: 0\n", "key 'protocol.fov_deg': must be > 0"),
    "fov_180": ("protocol:\n  fov_deg: 180\n", "key 'protocol.fov_deg': must be > 0 and < 180"),
    "camera_distance_negative": ("protocol:\n  camera_distance: -2\n", "key 'protocol.camera_distance': must be > 0"),
    "resolution_zero": ("protocol:\n  resolution: 0\n", "key 'protocol.resolution'"),
    "workers_negative": ("workers: -3\n", "key 'workers': must be >= 0"),
    "long_value_quoted_short": ("method: " + "x" * 100_000 + "\nworkers: -1\n", "key 'workers'"),
    "huge_bad_value": ("protocol:\n  background: " + "y" * 100_000 + "\n", "key 'protocol.background'"),
}


@pytest.mark.parametrize("name", sorted(YAML_CASES))
def test_hostile_eval_config(tmp_path, capsys, name):
    """Each bad config: one line naming the file and the key (values quoted short), exit 2, at load time."""
    import time

    from gceval.cli import main

    text, reason = YAML_CASES[name]
    p = tmp_path / "c.yaml"
    p.write_text(text)
    t = time.perf_counter()
    rc = main(["run", "--config", str(p), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and str(p) in err and reason in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1 and len(err) < 600, err[:1000]
    assert time.perf_counter() - t < 5 and not (tmp_path / "out").exists()
    print(f"[fuzz] config {name}: {err.strip()}")


RENDER_FLAGS = {"spp_zero": ["--spp", "0"], "workers_negative": ["--workers", "-1"], "fov_inf": ["--fov-deg", "inf"],
                "sampler_unknown": ["--sampler", "nope"], "resolution_small": ["--resolution", "3"]}


@pytest.mark.parametrize("name", sorted(RENDER_FLAGS))
def test_hostile_render_flags(tmp_path, capsys, name):
    """Bad flag values: exit 2 with the key (or, for a choice, argparse's usage line and error), nothing written."""
    from gcdata.cli import main

    try:
        rc = main(["render", str(tmp_path), str(tmp_path / "out"), *RENDER_FLAGS[name]])
    except SystemExit as e:  # argparse: a value outside the flag's choices
        rc = e.code
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err and err.strip(), err
    assert not (tmp_path / "out").exists()
    print(f"[fuzz] render {' '.join(RENDER_FLAGS[name])}: {err.strip().splitlines()[-1]}")


def _nested(width: int, depth: int) -> list:
    """What a YAML alias bomb expands to (width ** depth leaves, shared): quoting it in full would take minutes."""
    x = [0] * width
    for _ in range(depth - 1):
        x = [x] * width
    return x


def test_configs_built_in_python_are_checked():
    from gcdata.config import ConfigError
    from gcdata.paths import short
    from gcdata.render import RenderConfig
    from gceval.config import EvalConfig, ProtocolConfig

    for cls, kw, reason in [(RenderConfig, {"resolution": 3, "engine": "nope"}, "RenderConfig: key 'engine'"),
                            (RenderConfig, {"resolution": 3}, "RenderConfig: key 'resolution': must be >= 16"),
                            (RenderConfig, {"engine": "nope"}, "key 'engine': must be one of local, ray"),
                            (RenderConfig, {"spp": float("nan")}, "key 'spp': must be an integer"),
                            (ProtocolConfig, {"chamfer_samples": -5}, "key 'chamfer_samples'"),
                            (EvalConfig, {"name": "../x"}, "key 'name'"),
                            (EvalConfig, {"method_timeout_s": float("inf")}, "key 'method_timeout_s'"),
                            (RenderConfig, {"seed": _nested(9, 9)}, r"key 'seed': must be an integer, got \[\[\[")]:
        with pytest.raises(ConfigError, match=reason) as e:
            cls(**kw)
        assert len(str(e.value)) < 300
        print(f"[fuzz] {cls.__name__}({', '.join(f'{k}={short(v)}' for k, v in kw.items())}): {e.value}")


# -- damaged metadata (issue 24, item 9) and camera matrices (item 17): one line naming the file and the key -------
def _edit_json(p: Path, edit) -> Path:
    p.write_text(json.dumps(edit(json.loads(p.read_text()))))
    return p


def _edit_view(key: str, edit):
    """Damage the first view of cameras.json: ``edit(view)`` changes it in place."""
    def damage(a: Path) -> Path:
        def one(d):
            edit(d["views"][0])
            return d
        return _edit_json(a / "cameras.json", one)
    return damage


def _set_c2w(transform):
    def edit(v):
        m = np.array(v["c2w_opencv"])
        v["c2w_opencv"] = transform(m).tolist()
    return edit


def _drop(key):
    return lambda d: {k: v for k, v in d.items() if k != key}


METADATA_DAMAGE = {
    "meta_list": (lambda a: _write(a / "meta.json", b"[1, 2]"), "expected a JSON object, got a list"),
    "meta_no_seeding": (lambda a: _edit_json(a / "meta.json", _drop("seeding")), "key 'seeding.asset_key' is missing"),
    "meta_no_source": (lambda a: _edit_json(a / "meta.json", _drop("source")), "key 'source' is missing"),
    "meta_settings_list": (lambda a: _edit_json(a / "meta.json", lambda d: {**d, "settings": [1]}),
                           "key 'settings': expected an object, got a list"),
    "cameras_views_string": (lambda a: _edit_json(a / "cameras.json", lambda d: {**d, "views": "zigzag_000"}),
                             "key 'views': expected a list of objects, got the string 'zigzag_000'"),
    "cameras_fx_nan": (_edit_view("fx", lambda v: v["intrinsics"].update(fx=float("nan"))),
                       "intrinsics fx must be a positive finite number of pixels, got nan"),
    "cameras_fx_zero": (_edit_view("fx", lambda v: v["intrinsics"].update(fx=0)),
                        "intrinsics fx must be a positive finite number of pixels, got 0"),
    "cameras_singular": (_edit_view("c2w", _set_c2w(lambda m: np.vstack([np.zeros((3, 4)), m[3:]]))), "singular"),
    "cameras_scaled": (_edit_view("c2w", _set_c2w(lambda m: m @ np.diag([2.0, 2.0, 2.0, 1.0]))),
                       "not a rigid transform"),
    "cameras_mirrored": (_edit_view("c2w", _set_c2w(lambda m: m @ np.diag([-1.0, 1.0, 1.0, 1.0]))), "det = -1"),
    "cameras_sheared": (_edit_view("c2w", _set_c2w(lambda m: m @ np.array(
        [[1, 0.3, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]))), "not a rigid transform"),
}


@pytest.mark.parametrize("name", sorted(METADATA_DAMAGE))
def test_damaged_metadata_at_the_cli(tiny, tmp_path, name, capsys):
    """`gcdata simulate` on a render with one damaged file: that asset fails with one line naming the file and the
    key (or the matrix's fault), exit 1, no traceback."""
    from gcdata.cli import main

    damage, reason = METADATA_DAMAGE[name]
    shutil.copytree(tiny / "render", tmp_path / "render")
    target = damage(tmp_path / "render" / "sheet")
    rc = main(["simulate", str(tmp_path / "render"), str(tmp_path / "pairs"), "--quiet"])
    out, err = capsys.readouterr()
    line = next((l for l in out.splitlines() if "FAILED sheet" in l), "")
    assert rc == 1 and str(target) in line and reason in line, out + err
    assert "Traceback" not in out + err
    print(f"[fuzz] damaged {name}: {line.strip()}")


def _splits_doc(**splits):
    from gcdata.splits import SCHEMA

    return {"schema": SCHEMA, "splits": {"train": [], "val": [], "test": [], **splits}}


@pytest.mark.parametrize("name, doc, reason", [
    ("list", [["sheet"]], "expected a JSON object, got a list"),
    ("non_string_entry", _splits_doc(train=["sheet", 3]), "key 'splits.train': item 1 is int 3, expected a string"),
    ("dict_entry", _splits_doc(test=[{"id": "sheet"}]), "key 'splits.test': item 0 is an object, expected a string"),
    ("no_val", {"schema": "gcdata-splits/1", "splits": {"train": [], "test": []}}, "key 'splits.val' is missing"),
    ("other_schema", {**_splits_doc(), "schema": "x/2"}, "key 'schema': expected 'gcdata-splits/1'"),
])
def test_damaged_splits_at_the_cli(tiny, tmp_path, capsys, name, doc, reason):
    from gcdata.cli import main

    shutil.copytree(tiny / "render", tmp_path / "render")
    (tmp_path / "render" / "splits.json").write_text(json.dumps(doc))
    assert main(["split", str(tmp_path / "render")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(tmp_path / "render" / "splits.json") in err and reason in err, err
    print(f"[fuzz] splits.json {name}: {err}")


def test_index_line_without_task(tiny, tmp_path):
    from gcdata.dataset import PairDataset
    from gcdata.errors import LayoutError

    shutil.copytree(tiny / "pairs", tmp_path / "pairs")
    index = tmp_path / "pairs" / "index.jsonl"
    lines = index.read_text().splitlines()
    broken = {k: v for k, v in json.loads(lines[1]).items() if k != "task"}
    index.write_text("\n".join([lines[0], json.dumps(broken)] + lines[2:]) + "\n")
    with pytest.raises(LayoutError) as e:
        PairDataset(tmp_path / "pairs")
    assert str(e.value) == f"{index}: line 2: key 'task' is missing", e.value
    print(f"[fuzz] index line without task: {e.value}")


def test_cameras_refuse_singular_and_non_rigid():
    """The camera model itself refuses what no camera is (any code path that builds one)."""
    from gcdata.camera import Camera, Intrinsics, orbit_camera

    good = orbit_camera(Intrinsics.from_fov(40, 32), 30.0, 10.0, 2.0)
    for m, reason in ((np.diag([1.0, 1.0, 1.0, 0.0]), "bottom row"), (np.diag([0.0, 0.0, 0.0, 1.0]), "singular"),
                      (good.c2w @ np.diag([1.0, 1.0, 1.001, 1.0]), "not a rotation")):
        with pytest.raises(ValueError, match=reason):
            Camera(good.intrinsics, m)
    for bad in ({"fx": -1.0}, {"cy": float("inf")}, {"width": 0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            Intrinsics(**{**good.intrinsics.to_dict(), **bad})
    print("[fuzz] cameras: singular, scaled, mirrored, sheared c2w and bad intrinsics refused by the camera model")


# -- plug-ins (item 10): one line naming the spec and the cause, before any work -------------------------------------
PLUGIN_MODULES = {
    "fz_raises": "raise RuntimeError('weights missing at import')\n",
    "fz_syntax": "def f(:\n",
    "fz_exits": "import sys\nsys.exit(3)\n",
    "fz_parts": ("from gceval.methods import Method\nfrom gceval.completers import ImageCompleter\n"
                 "class CtorRaises(Method):\n    def __init__(self, options=None):\n"
                 "        raise RuntimeError('no GPU')\n    def reconstruct(self, inp):\n        pass\n"
                 "class CtorExits(CtorRaises):\n    def __init__(self, options=None):\n        raise SystemExit(5)\n"
                 "class CompleterCtorRaises(ImageCompleter):\n    def __init__(self, options=None):\n"
                 "        raise OSError('checkpoint.pt not found')\n    def complete_image(self, step):\n        pass\n"
                 "NOT_A_CLASS = 3\n"),
}
PLUGIN_CASES = [
    (["--method", "fz_raises:M"], "importing 'fz_raises' failed (RuntimeError: weights missing at import)"),
    (["--method", "fz_syntax:M"], "importing 'fz_syntax' failed (SyntaxError in"),
    (["--method", "fz_exits:M"], "importing 'fz_exits' failed (it called sys.exit(3))"),
    (["--method", ":"], "method ':': not a module:Class spec"),
    (["--method", ".rel:X"], "method '.rel:X': not a module:Class spec"),
    (["--method", "fz_parts:"], "not a module:Class spec"),
    (["--method", "no_such_module_fz:X"], "cannot import 'no_such_module_fz'"),
    (["--method", "fz_parts:Missing"], "'fz_parts' has no 'Missing'"),
    (["--method", "fz_parts:NOT_A_CLASS"], "fz_parts:NOT_A_CLASS is a int, not a class"),
    (["--method", "builtins:object"], "builtins:object has no reconstruct() method"),
    (["--method", "gceval.methods:Method"], "gceval.methods:Method is abstract (it does not implement reconstruct)"),
    (["--method", "fz_parts:CtorRaises"], "constructing fz_parts:CtorRaises raised RuntimeError: no GPU"),
    (["--method", "fz_parts:CtorExits"], "constructing fz_parts:CtorExits called sys.exit(5)"),
    (["--method", "ours", "--image-completer", "fz_parts:CompleterCtorRaises"],
     "image completer 'fz_parts:CompleterCtorRaises': constructing fz_parts:CompleterCtorRaises raised OSError"),
    (["--method", "ours", "--image-completer", "fz_raises:M"], "image completer 'fz_raises:M': importing 'fz_raises'"),
    (["--method", "ours", "--depth-completer", "builtins:object"], "has no complete_depth() method"),
    (["--method", "ours", "--depth-estimator", "gceval.completers:DepthEstimator"],
     "depth estimator 'gceval.completers:DepthEstimator': gceval.completers:DepthEstimator is abstract"),
    (["--method", "ours", "--depth-estimator", ".x:Y"], "depth estimator '.x:Y': not a module:Class spec"),
]


@pytest.mark.parametrize("i", range(len(PLUGIN_CASES)))
def test_bad_plugins_at_the_cli(tmp_path, monkeypatch, capsys, i):
    from gceval.cli import main

    for name, code in PLUGIN_MODULES.items():
        (tmp_path / f"{name}.py").write_text(code)
        sys.modules.pop(name, None)
    monkeypatch.syspath_prepend(str(tmp_path))
    args, reason = PLUGIN_CASES[i]
    assert main(["run", *args, "--out", str(tmp_path / "out"), "--quiet"]) == 2
    out, err = capsys.readouterr()
    assert len(err.strip().splitlines()) == 1 and reason in err and "Traceback" not in out + err, err
    assert not (tmp_path / "out" / "ground_truth").exists()  # refused before any work
    print(f"[fuzz] plug-in {' '.join(args)}: {err.strip()}")


# -- methods that exit, crash or give what cannot be meshed; identical images (items 10, 12, 16) --------------------
EVAL_SMALL = ["--resolution", "32", "--spp", "1", "--albedo-samples", "1", "--chamfer-samples", "500",
              "--poisson-depth", "5", "--random-views", "0", "--quiet"]


@pytest.fixture(scope="module")
def eval_root(tmp_path_factory):
    """One garment's protocol ground truth at 32 px, rendered by a first `gceval run` (of `CopiesTruth`, whose
    outputs the tests below score and read back), to run hostile methods on."""
    from gceval.cli import main

    root = tmp_path_factory.mktemp("eval")
    write_obj(root / "assets" / "sheet")
    assert main(["run", "--method", "plugin_parts:CopiesTruth", "--assets", str(root / "assets"), "--out",
                 str(root / "out"), *EVAL_SMALL]) == 0
    return root


def test_hostile_method_fails_its_assets_with_workers_1(eval_root, capsys):
    """`--workers 1` contains a method's sys.exit and segfault as `--workers 2` does: each asset fails by name (the
    run goes on to the next), summary.json is written, exit 1. A point cloud Poisson cannot mesh is named too."""
    from gceval.cli import main

    for name in ("a_exits", "b_segv", "c_one_point"):
        write_obj(eval_root / "hostile" / name)
    rc = main(["run", "--method", "plugin_parts:Hostile", "--workers", "1", "--assets", str(eval_root / "hostile"),
               "--out", str(eval_root / "out"), *EVAL_SMALL])
    out, err = capsys.readouterr()
    failed = json.loads((eval_root / "out" / "Hostile" / "summary.json").read_text())["failed"]
    assert rc == 1 and "3 failed" in out and "Traceback" not in out, out + err
    for asset, reason in (("a_exits", "a_exits: method 'Hostile' reconstruct raised SystemExit: 4"),
                          ("b_segv", "b_segv: worker process died (killed by SIGSEGV) while working on this asset"),
                          ("c_one_point", "c_one_point: method 'Hostile': its point cloud cannot be meshed: 1 "
                                          "point(s): Screened Poisson needs at least 10 to mesh")):
        assert reason in failed[asset] and "\n" not in failed[asset], failed
        print(f"[fuzz] method {asset}: {failed[asset]}")


def test_poisson_refuses_what_it_cannot_mesh():
    from gceval.meshing import MeshingError, poisson_mesh

    pts = np.random.default_rng(0).normal(size=(200, 3)) * 0.2
    for points, normals, reason in ((pts[:1], None, r"1 point\(s\)"), (pts, np.zeros_like(pts), "normals is zero")):
        with pytest.raises(MeshingError, match=reason) as e:
            poisson_mesh(points, normals, None, depth=5)
        print(f"[fuzz] poisson: {e.value}")


def test_identical_images_score_psnr_null(eval_root):
    """A method whose novel views are the ground truth's own bytes scores PSNR inf (null), SSIM 1, LPIPS 0 on every
    view: both sides are decoded from their 8-bit values by one function."""
    nvs = json.loads((eval_root / "out" / "CopiesTruth" / "summary.json").read_text())["assets"]["sheet"]["nvs"]
    assert nvs["psnr"] is None and all(v["psnr"] is None for v in nvs["per_view"].values()), nvs
    assert nvs["ssim"] == 1.0 and nvs["lpips"] < 1e-9, nvs
    print(f"[fuzz] identical novel views: PSNR {nvs['psnr']}, SSIM {nvs['ssim']}, LPIPS {nvs['lpips']}")


def test_method_json_is_the_same_from_two_working_directories(eval_root, tmp_path, monkeypatch):
    """The same precomputed run started from two working directories, with --pred and --out spelled relative to
    each, writes the same method.json and metrics.json bytes (timings aside) and the same summary."""
    from gceval.cli import main

    def run(cwd: Path, up: str, *extra) -> dict:
        cwd.mkdir(parents=True, exist_ok=True)
        monkeypatch.chdir(cwd)
        assert main(["run", "--method", "precomputed", "--pred", f"{up}out/CopiesTruth", "--assets",
                     str(eval_root / "assets"), "--out", f"{up}out", *EVAL_SMALL, *extra]) == 0
        a = eval_root / "out" / "precomputed-CopiesTruth"
        metrics = json.loads((a / "sheet" / "metrics.json").read_text())
        summary = json.loads((a / "summary.json").read_text())
        metrics.pop("timings")
        summary["assets"]["sheet"].pop("timings")
        return {"method.json": (a / "sheet" / "method.json").read_bytes(), "metrics": metrics, "summary": summary}

    first = run(eval_root / "a", "../")
    second = run(eval_root / "b" / "c", "../../", "--force")
    assert first == second
    recorded = json.loads(first["method.json"])["mesh"]
    assert recorded == (eval_root / "out" / "CopiesTruth" / "sheet" / "mesh.ply").resolve().as_posix(), recorded
    assert json.loads((eval_root / "out" / "CopiesTruth" / "sheet" / "method.json").read_text())["mesh"] == "mesh.ply"
    print(f"[fuzz] method.json from two working directories: same bytes; mesh recorded as {recorded}")


# -- pipes (item 12) -------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("cli, args", [("gceval.cli", "methods"), ("gcdata.cli", "render --help")])
def test_output_into_a_closed_pipe_ends_quietly(tmp_path, cli, args):
    err = tmp_path / "err.txt"
    r = subprocess.run(["sh", "-c", f"'{sys.executable}' -m {cli} {args} 2>'{err}' | head -n 0"], cwd=ROOT)
    assert r.returncode == 0 and err.read_text() == "", err.read_text()
    print(f"[fuzz] {cli.split('.')[0]} {args} | head -n 0: nothing on stderr")


# -- PLY point clouds: ASCII like binary, the colour type decides (items 13, 14) -----------------------------------


def test_ascii_point_clouds_and_colour_types(tiny, tmp_path, capsys):
    """The simulator's cloud written as ASCII PLY reads like the binary file (points, colours, normals) through the
    one PLY point reader (`precomputed` and `gceval chamfer`), and gives the same Chamfer at the CLI; float colours
    are taken as they are, uchar colours / 255; float colours outside [0, 1] are refused naming the file."""
    from gcdata.errors import AssetError
    from gcdata.exchange import load_point_cloud
    from gcdata.exchange.ply import read_point_cloud_attributes
    from gceval.cli import main

    binary = tiny / "pairs" / "sheet" / "pointcloud.ply"
    ref = read_point_cloud_attributes(binary)
    k = np.rint(ref["rgb"] * 255)
    (tmp_path / "ascii.ply").write_text(_ply_text(ref["xyz"], k, "uchar"))
    (tmp_path / "float.ply").write_text(_ply_text(ref["xyz"], ref["rgb"], "float"))
    for name in ("ascii.ply", "float.ply"):
        got = read_point_cloud_attributes(tmp_path / name)
        assert np.allclose(got["xyz"], ref["xyz"], atol=1e-6) and np.allclose(got["rgb"], ref["rgb"], atol=1e-7), name
        assert np.array_equal(load_point_cloud(tmp_path / name), got["xyz"])
    out = {}
    for name, path in (("binary", binary), ("ascii", tmp_path / "ascii.ply")):
        assert main(["chamfer", str(path), str(tiny / "render" / "sheet"), "--samples", "2000", "--json"]) == 0
        out[name] = json.loads(capsys.readouterr().out)["chamfer"]
    assert abs(out["binary"] - out["ascii"]) < 1e-6, out
    (tmp_path / "bright.ply").write_text(_ply_text(ref["xyz"][:5], k[:5], "float"))  # 8-bit values stored as float
    with pytest.raises(AssetError, match="float vertex colours must lie in") as e:
        read_point_cloud_attributes(tmp_path / "bright.ply")
    assert str(tmp_path / "bright.ply") in str(e.value)
    print(f"[fuzz] ASCII PLY cloud: read like binary, Chamfer {out['ascii']:.6f} = {out['binary']:.6f}; "
          f"float colours kept; {e.value}")
