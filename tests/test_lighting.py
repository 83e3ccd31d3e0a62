"""Lighting: the environment Mitsuba sees is the one specified, the rendered shading is the irradiance it gives
(checked on a convex sphere against a numerical integral of the map, independent of the renderer), presets and a
user's map, seeded random lighting recorded in meta.json, and the shape cue measured on untextured outfits."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh

from conftest import ASSETS, require_shared


def _sphere(folder):
    folder.mkdir(parents=True, exist_ok=True)
    trimesh.creation.icosphere(subdivisions=5).export(folder / "ball.obj")  # no material: the default colour
    return folder


def _render(inputs, out, **over):
    from gcdata.render import load_render_config, render_dataset

    cfg = load_render_config(None, {"resolution": 96, "spp": 256, "trajectories": ["zigzag"], "zigzag_step_deg": 90,
                                    "write_linear_exr": True, "max_rotation_deg": 0.0, **over})
    s = render_dataset([inputs], out, cfg, show_progress=False)
    assert s.ok, s.text()
    return s


def test_mitsuba_sees_the_specified_sky():
    """The map handed to Mitsuba's envmap, evaluated by the emitter in random directions, is the sky function
    (bright above, dark below, the key lobe towards azimuth 30, elevation 50)."""
    import drjit as dr
    import mitsuba as mi

    from gcdata.render import lighting as L
    from gcdata.render.variant import choose_variant

    choose_variant()
    light = L.Lighting("sky")
    em = mi.load_dict(L.emitter(light))
    d = np.random.default_rng(0).normal(size=(4000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    si = dr.zeros(mi.SurfaceInteraction3f, len(d))
    si.wi = mi.Vector3f(*[mi.Float(-d[:, i].astype(np.float32)) for i in range(3)])
    got = np.array(em.eval(si))[0]
    m = L.sky_map(light)[..., 0]
    raw = lambda x: L.SKY_BOTTOM + (1 - L.SKY_BOTTOM) * 0.5 * (x[..., 1] + 1) + \
        L.KEY_WEIGHT * np.clip(x @ L.direction(L.KEY_AZIMUTH_DEG, L.KEY_ELEVATION_DEG), 0, None) ** L.KEY_EXPONENT
    want = raw(d) * (m.max() / raw(L.map_directions(*m.shape)).max())
    rel = np.abs(got - want) / want
    # at the pixel-centre directions of the documented convention the emitter returns the map's pixels exactly
    centres = L.map_directions(*m.shape).reshape(-1, 3)
    si = dr.zeros(mi.SurfaceInteraction3f, len(centres))
    si.wi = mi.Vector3f(*[mi.Float(-centres[:, i].astype(np.float32)) for i in range(3)])
    conv = np.abs(np.array(em.eval(si))[0] - m.reshape(-1)) / m.reshape(-1)
    print(f"envmap at the map's pixel centres: max rel. error {conv.max():.1e}; in random directions vs the "
          f"continuous sky function: median {np.median(rel):.4f}, p99 {np.quantile(rel, 0.99):.4f}")
    assert conv.max() < 1e-3
    assert np.median(rel) < 0.03 and np.quantile(rel, 0.99) < 0.1
    assert L.max_irradiance(m) == pytest.approx(math.pi, rel=1e-9)


def test_sphere_shading_is_the_sky_irradiance(tmp_path):
    """On a convex sphere nothing is occluded, so each pixel's linear colour is base colour x E(n) / pi with E the
    cosine-weighted integral of the map around the surface normal -- computed here by numpy from the map alone."""
    from gcdata.imageio import read_exr
    from gcdata.layout.render import AssetDir
    from gcdata.render import lighting as L

    _render(_sphere(tmp_path / "in"), tmp_path / "out")
    adir = AssetDir(tmp_path / "out/ball")
    meta = adir.meta()
    assert meta["lighting"]["kind"] == "sky" and meta["lighting"]["key_azimuth_deg"] == 30.0
    albedo = np.array(meta["parts"][0]["base_color_linear"])
    m = L.sky_map(L.Lighting.from_record(meta["lighting"]))[..., 0]
    dirs = L.map_directions(*m.shape).reshape(-1, 3)
    weight = (m * L._solid_angles(*m.shape)).reshape(-1)
    errs = []
    for view in adir.views():
        lin = read_exr(adir.root / view.files.rgb_linear)["RGBA"]
        rgb, full = lin[..., :3], lin[..., 3] > 0.999
        n = read_exr(adir.root / view.files.normal)["normal"][full]
        shade = rgb[full] / albedo
        expected = (np.clip(n @ dirs.T, 0, None) @ weight) / math.pi
        errs.append(shade.mean(1) - expected)
        # the shading varies with the normal: the top of the sphere is brighter than its bottom
        assert expected.max() > 1.6 * expected.min()
    err = np.concatenate(errs)
    print(f"sphere shading vs map irradiance: mean error {err.mean():+.4f} (bias), median |error| "
          f"{np.median(np.abs(err)):.4f} (256 spp noise), shading range {expected.min():.2f}..{expected.max():.2f}")
    assert abs(err.mean()) < 0.003 and np.median(np.abs(err)) < 0.02


def test_user_envmap_and_uniform(tmp_path):
    """A user's EXR map lights the scene as it says (a map bright on +X lights the sphere's +X side; turned by 180
    degrees, the -X side); a constant map of 1 gives the uniform preset's image up to noise."""
    from gcdata.imageio import read_exr, write_exr
    from gcdata.layout.render import AssetDir
    from gcdata.render import lighting as L

    _sphere(tmp_path / "in")
    h, w = 32, 64
    d = L.map_directions(h, w)
    write_exr(tmp_path / "east.exr", {"R": np.where(d[..., 0] > 0, 2.0, 0.1).astype(np.float32),
                                      "G": np.where(d[..., 0] > 0, 2.0, 0.1).astype(np.float32),
                                      "B": np.where(d[..., 0] > 0, 2.0, 0.1).astype(np.float32)})
    write_exr(tmp_path / "one.exr", {c: np.ones((h, w), np.float32) for c in "RGB"})
    sides = {}
    for name, over in (("east", {"lighting": "envmap", "envmap": str(tmp_path / "east.exr")}),
                       ("west", {"lighting": "envmap", "envmap": str(tmp_path / "east.exr"),
                                 "envmap_rotation_deg": 180.0}),
                       ("one", {"lighting": "envmap", "envmap": str(tmp_path / "one.exr")}),
                       ("uniform", {"lighting": "uniform"})):
        _render(tmp_path / "in", tmp_path / name, **over)
        adir = AssetDir(tmp_path / name / "ball")
        v = adir.views()[0]  # the front view: +X is the image's right half
        lin = read_exr(adir.root / v.files.rgb_linear)["RGBA"][..., 0]
        sides[name] = (float(lin[:, 48:].sum()), float(lin[:, :48].sum()), lin)
        rec = adir.meta()["lighting"]
        assert rec["kind"] == over["lighting"]
        if over["lighting"] == "envmap":
            assert len(rec["sha256"]) == 64 and rec["rotation_deg"] == over.get("envmap_rotation_deg", 0.0)
    assert sides["east"][0] > 1.5 * sides["east"][1] and sides["west"][1] > 1.5 * sides["west"][0]
    # turned by 180 degrees about +Y, the map lights the mirror image: the sides swap
    assert sides["west"][1] == pytest.approx(sides["east"][0], rel=0.03)
    assert sides["west"][0] == pytest.approx(sides["east"][1], rel=0.03)
    diff = np.abs(sides["one"][2] - sides["uniform"][2]).mean() / sides["uniform"][2].mean()
    assert diff < 0.02, diff


def test_lighting_errors_name_the_key(tmp_path):
    from gcdata.errors import ConfigError
    from gcdata.render import load_render_config

    with pytest.raises(ConfigError, match="key 'lighting'"):
        load_render_config(None, {"lighting": "studio"})
    with pytest.raises(ConfigError, match=r"key 'envmap'.*nothere.exr: file not found"):
        load_render_config(None, {"lighting": "envmap", "envmap": str(tmp_path / "nothere.exr")})
    with pytest.raises(ConfigError, match="key 'envmap'.*needs an EXR or HDR file"):
        load_render_config(None, {"lighting": "envmap"})


def test_random_lighting_is_seeded_recorded_and_per_asset(tmp_path):
    """random_lighting: each asset its own draw (from its content and the seed), written to meta.json; the same
    bytes again; off, the preset."""
    from gcdata.layout.render import AssetDir

    _sphere(tmp_path / "in")
    trimesh.creation.box().export(tmp_path / "in" / "box.obj")
    flags = {"random_lighting": True, "resolution": 48, "spp": 8, "write_linear_exr": False}
    _render(tmp_path / "in", tmp_path / "a", **flags)
    _render(tmp_path / "in", tmp_path / "b", **flags)
    la, lb = (AssetDir(tmp_path / "a" / n).meta()["lighting"] for n in ("ball", "box"))
    assert la != lb and "lighting" in AssetDir(tmp_path / "a/ball").meta()["seeding"]["purposes"]
    assert -60.0 <= la["key_azimuth_deg"] <= 120.0 and 20.0 <= la["key_elevation_deg"] <= 70.0
    assert (tmp_path / "a/ball/rgb/zigzag_001.png").read_bytes() == (tmp_path / "b/ball/rgb/zigzag_001.png").read_bytes()
    assert AssetDir(tmp_path / "b/ball").meta()["lighting"] == la


def test_sky_shows_the_shape_of_untextured_outfits(tmp_path):
    """The measure of issue 10: on shared outfits stripped of their materials, the spread of luminance inside the
    mask is larger under the default (sky) than under the uniform environment, on every view."""
    require_shared()
    from gcdata.imageio import read_png

    src = tmp_path / "untextured"
    for name in ("male_elegantsuit01", "female_casualsuit01"):
        m = trimesh.load(ASSETS / f"garments/{name}/{name}.obj", process=False, force="mesh")
        (src / name).mkdir(parents=True)
        trimesh.Trimesh(m.vertices, m.faces, process=False).export(src / name / f"{name}.obj")
    stats = {}
    for light in ("uniform", "sky"):
        _render(src, tmp_path / light, lighting=light, resolution=256, spp=64, write_linear_exr=False,
                zigzag_step_deg=60)
        for name in ("male_elegantsuit01", "female_casualsuit01"):
            for view in sorted((tmp_path / light / name / "rgb").glob("*.png")):
                im = read_png(view).astype(np.float64)
                mask = read_png(tmp_path / light / name / "mask" / view.name) > 127
                lum = (0.2126 * im[..., 0] + 0.7152 * im[..., 1] + 0.0722 * im[..., 2])[mask]
                stats[(light, name, view.stem)] = (lum.std(), np.percentile(lum, 95) - np.percentile(lum, 5))
    rows = {}
    for (light, name, view), (std, rng) in stats.items():
        if light == "sky":
            u = stats[("uniform", name, view)]
            rows[(name, view)] = (u[0], std, u[1], rng)
            assert std > 1.2 * u[0] and rng > 1.4 * u[1], (name, view, u, (std, rng))
    print(json.dumps({f"{n}/{v}": {"std uniform": round(a, 1), "std sky": round(b, 1), "p95-p5 uniform": round(c, 1),
                                   "p95-p5 sky": round(d, 1)} for (n, v), (a, b, c, d) in rows.items()}, indent=1))
