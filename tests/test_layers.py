"""Render layers (gcdata.layout.render.LAYERS, `gcdata render --layers`) against what they must show, computed here
independently (Embree ray casts of the written mesh, texture lookups in numpy), and the layer set's place in
resume, configs and the later stages."""

import numpy as np
import pytest

from conftest import ASSETS, require_shared, shared_assets

from gcdata.imageio import linear_to_srgb
from gcdata.layout.render import DEFAULT_LAYERS, LAYER_NAMES, LAYERS, AssetDir

ALL = list(LAYER_NAMES)


def _render(tmp_path, inputs, **overrides):
    from gcdata.render import load_render_config, render_dataset

    cfg = load_render_config(None, {"resolution": 96, "spp": 4, "trajectories": ["zigzag"], **overrides})
    summary = render_dataset(inputs, tmp_path, cfg, show_progress=False)
    assert summary.ok, summary.text()
    return summary


@pytest.fixture(scope="module")
def samples(tmp_path_factory):
    from gcdata.samples import write_samples

    folder = tmp_path_factory.mktemp("layer_samples")
    write_samples(folder, seed=0)
    return folder


@pytest.fixture(scope="module")
def all_layers(samples, tmp_path_factory):
    """The multi-part sample garments (t-shirt: collar, sleeves, body; trousers: 4 parts) with every layer."""
    out = tmp_path_factory.mktemp("all_layers")
    _render(out, [samples / "tshirt", samples / "trousers"], layers=ALL, zigzag_step_deg=90.0)
    return out


def test_parts_agree_with_an_embree_ray_cast(all_layers):
    """Per pixel centre, the part of the face Embree (trimesh/embreex) hits in mesh.glb = the parts layer, on >= 99.9%
    of the pixels either calls garment; meta.json names every value by its part's component and material."""
    import trimesh

    for aid in ("tshirt", "trousers"):
        adir = AssetDir(all_layers / aid)
        mesh = adir.load_mesh()
        v, f, part_of_face = mesh.merged()
        inter = trimesh.ray.ray_pyembree.RayMeshIntersector(trimesh.Trimesh(v, f, process=False))
        agree = total = 0
        seen = set()
        for view in adir.views():
            cam = view.camera
            o, d = cam.rays()
            tri, ray = inter.intersects_id(o, d, multiple_hits=False)
            expected = np.full(cam.height * cam.width, -1)
            expected[ray] = part_of_face[tri]
            got = adir.read_layer("parts", view.files).ravel()
            garment = (expected >= 0) | (got >= 0)
            agree += int(np.sum(garment & (got == expected)))
            total += int(garment.sum())
            seen |= set(np.unique(got[got >= 0]).tolist())
            assert np.array_equal(got >= 0, adir.read_mask(view.files).ravel())  # the mask's own ray
        print(aid, f"parts agree with Embree on {agree}/{total} garment pixels")
        assert agree >= 0.999 * total, f"{aid}: parts agree on {agree}/{total} garment pixels"
        assert seen == set(range(len(mesh.parts))), f"{aid}: parts seen {seen}"
        values = adir.meta()["layers"]["parts"]["values"]
        assert values[0] == {"value": 0, "name": "background"}
        assert [(e["value"], e["component"], e["material"]) for e in values[1:]] == \
            [(i + 1, p.name, p.material.name) for i, p in enumerate(mesh.parts)]


def test_albedo_is_the_texture_at_the_hit_point(tmp_path):
    """The albedo layer = the mean over its 4x4 sub-pixel rays of the texture at each ray's hit, found here with
    Embree (barycentric UV of the hit) and a bilinear lookup in numpy (test_render._expected_colour).

    Tolerance: the layer is stored as 8-bit sRGB, so a correct pixel is within 0.5 code values of the reference
    (rounding), plus float32-vs-float64 hit points and texel weights, far below a code value (measured: max 0.4999
    on fully covered pixels). A sub-ray within float error of a UV seam could take the other side's texel, so 99.9%
    of fully covered pixels must be within 0.51 code values and none beyond 2."""
    require_shared()
    from test_render import _expected_colour

    entry = next(e for e in shared_assets() if e["id"] == "female_casualsuit01")
    _render(tmp_path, [ASSETS / entry["path"]], layers=["albedo"], zigzag_step_deg=180.0)  # front and back
    adir = AssetDir(tmp_path / "female_casualsuit01")
    mesh = adir.load_mesh()
    v, f, _ = mesh.merged()
    for view in adir.views():
        stored = adir.read_layer("albedo", view.files)  # sRGB values as stored, straight alpha
        expected, full = _expected_colour(view.camera, v, f, mesh.parts[0].uv, mesh.parts[0].material.texture)
        sel = full & (stored[..., 3] == 1.0)
        assert sel.sum() > 300
        err = np.abs(stored[sel][:, :3] - linear_to_srgb(expected[sel])) * 255.0  # sRGB code values
        print(view.name, "albedo error in code values: median", np.median(err), "p99", np.quantile(err, 0.99),
              "max", err.max())
        assert np.mean(err <= 0.51) >= 0.999 and err.max() <= 2.0, (np.mean(err <= 0.51), err.max())
        # alpha = coverage: the pixels the reference's rays all hit are the ones the layer calls fully covered
        assert np.mean(full == (stored[..., 3] == 1.0)) > 0.99


def test_default_layers_keep_their_bytes_and_other_sets_resume_by_layers(samples, all_layers, tmp_path):
    """The default set writes the four old layers and the nerfstudio depth, no new key in meta.json or its settings; a layer's bytes do not
    depend on which other layers are rendered; a re-run with another layer set renders again (and drops the folders
    of layers no longer asked for), the same set is skipped."""
    from gcdata.config import fingerprint
    from gcdata.render import load_render_config

    out = tmp_path / "default"
    _render(out, [samples / "tshirt"], zigzag_step_deg=90.0)
    adir = AssetDir(out / "tshirt")
    meta = adir.meta()
    assert "layers" not in meta and "layers" not in meta["settings"]
    assert meta["settings_fingerprint"] == fingerprint(meta["settings"])
    assert sorted(p.name for p in adir.root.iterdir() if p.is_dir()) == ["depth", "depth_ns", "mask", "normal", "rgb"]
    full = AssetDir(all_layers / "tshirt")
    for view in adir.views():
        assert set(view.files) == {"rgb", "depth", "depth_ns", "mask", "normal"}
        for rel in view.files.values():
            assert (adir.root / rel).read_bytes() == (full.root / rel).read_bytes(), rel
    assert load_render_config(None, {"layers": ["normals", "mask", "depth_ns", "depth", "rgb"]}).output_settings() == \
        load_render_config(None, {}).output_settings()

    s = _render(out, [samples / "tshirt"], layers=["rgb", "parts"], zigzag_step_deg=90.0)
    assert s.done == ["tshirt"] and adir.meta()["settings"]["layers"] == ["rgb", "parts"]
    assert sorted(p.name for p in adir.root.iterdir() if p.is_dir()) == ["parts", "rgb"]
    assert _render(out, [samples / "tshirt"], layers=["parts", "rgb"], zigzag_step_deg=90.0).skipped == ["tshirt"]


def test_simulate_and_gceval_name_the_layer_a_render_lacks(samples, tmp_path):
    """A render with the layers a stage reads works (no normals: simulate does not read them); one without a layer
    it reads is refused, naming the layer."""
    from gcdata.errors import LayoutError
    from gcdata.simulate import load_simulate_config, simulate_dataset
    from gceval.evaluate import protocol_views

    _render(tmp_path / "enough", [samples / "skirt"], layers=["rgb", "depth", "mask"], resolution=32,
            trajectories=["zigzag", "random"])
    s = simulate_dataset(tmp_path / "enough", tmp_path / "p0", load_simulate_config(None, {}), show_progress=False)
    assert s.ok, s.text()
    from gceval.protocol import PROTOCOLS

    protocol = PROTOCOLS["garmentcrafter-v1"]
    _render(tmp_path / "r", [samples / "skirt"], layers=["rgb", "mask"], resolution=32,
            trajectories=["zigzag", "random", "eval12", "eval6"], view_tables=protocol.view_tables())
    s = simulate_dataset(tmp_path / "r", tmp_path / "p", load_simulate_config(None, {}), show_progress=False)
    assert "'depth' layer, which gcdata simulate needs" in s.failed["skirt"], s.failed
    with pytest.raises(LayoutError, match="no 'depth' layer, which gceval"):
        protocol_views(AssetDir(tmp_path / "r" / "skirt"), protocol)


def test_layers_key_and_flag():
    from gcdata.cli import main
    from gcdata.config import ConfigError
    from gcdata.render import load_render_config

    assert load_render_config(None, {}).layers == list(DEFAULT_LAYERS)
    with pytest.raises(ConfigError, match="key 'layers'.*must be one of"):
        load_render_config(None, {"layers": ["rgb", "segmentation"]})
    with pytest.raises(ConfigError, match="named twice"):
        load_render_config(None, {"layers": ["rgb", "rgb"]})
    import argparse

    from gcdata.config import add_config_flags, overrides_from_args
    from gcdata.render import RenderConfig

    p = argparse.ArgumentParser()
    add_config_flags(p, RenderConfig)
    for argv in (["--layers", "rgb,parts"], ["--layers", "rgb", "parts"]):
        assert overrides_from_args(p.parse_args(argv), RenderConfig)["layers"] == ["rgb", "parts"]
    with pytest.raises(SystemExit):
        main(["render", "a", "b", "--layers", "rgb,segmentation"])
    assert set(LAYERS) == set(LAYER_NAMES) | {"rgb_linear"}


def test_encode_rgba_is_the_plain_rule_on_every_pixel():
    """The stored 8-bit RGBA (worked out on the covered pixels only, found once by index) equals the plain rule on
    every pixel: sRGB of the un-premultiplied colour where alpha > 0, colour 0 elsewhere, alpha rounded; a NaN alpha
    anywhere is refused."""
    from gcdata.imageio import linear_to_srgb, to_uint8
    from gcdata.layout.render import encode_rgba

    rng = np.random.default_rng(3)
    x = (rng.random((61, 47, 4)) * 1.2 - 0.1).astype(np.float32)
    x[rng.random((61, 47)) < 0.6] = 0.0
    alpha = np.clip(x[..., 3], 0.0, 1.0)
    x[..., :3] *= alpha[..., None]
    fg = alpha > 0
    safe = np.where(fg, alpha, 1.0)[..., None]
    want = np.zeros((61, 47, 4), np.uint8)
    want[..., :3] = np.where(fg[..., None], to_uint8(linear_to_srgb(x[..., :3] / safe)), 0)
    want[..., 3] = to_uint8(alpha)
    assert 0.2 < fg.mean() < 0.6 and np.array_equal(encode_rgba(x), want)
    x[5, 7, 3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        encode_rgba(x)
