import json

import numpy as np
import pytest
import trimesh

from gcdata.imageio import write_png
from gceval.cli import main


@pytest.fixture
def imgs(tmp_path):
    r = np.random.default_rng(0)
    a = r.random((48, 48, 3))
    b = np.clip(a + 0.05 * r.standard_normal(a.shape), 0, 1)
    write_png(tmp_path / "a.png", a)
    write_png(tmp_path / "b.png", b)
    return tmp_path


def test_image_metrics_json(imgs, capsys):
    assert main(["image-metrics", str(imgs / "a.png"), str(imgs / "b.png"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"psnr", "ssim", "lpips", "options"} <= set(out)
    assert 20 < out["psnr"] < 40 and 0 < out["ssim"] < 1 and 0 < out["lpips"] < 1
    assert out["options"]["background"] == "white" and out["options"]["region"] == "full_frame"


def test_image_metrics_identical_and_mask(imgs, capsys):
    m = np.zeros((48, 48), np.uint8)
    m[10:30, 10:30] = 255
    write_png(imgs / "m.png", m)
    assert main(["image-metrics", str(imgs / "a.png"), str(imgs / "a.png"), "--mask", str(imgs / "m.png"),
                 "--background", "black", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["psnr"] is None and out["lpips"] == 0.0  # inf: null in JSON (docs/results.md)
    assert out["options"]["region"] == "mask" and out["options"]["mask_pixels"] == 400


def _err(capsys):
    e = capsys.readouterr().err.strip()
    assert len(e.splitlines()) == 1
    return e


def test_image_metrics_errors(imgs, capsys):
    write_png(imgs / "small.png", np.zeros((40, 48, 3)))
    assert main(["image-metrics", str(imgs / "a.png"), str(imgs / "small.png")]) != 0
    assert "small.png" in _err(capsys)
    write_png(imgs / "empty.png", np.zeros((48, 48), np.uint8))
    assert main(["image-metrics", str(imgs / "a.png"), str(imgs / "b.png"), "--mask", str(imgs / "empty.png")]) != 0
    e = _err(capsys)
    assert "empty.png" in e and "empty" in e
    (imgs / "bad.png").write_bytes(b"not a png")
    assert main(["image-metrics", str(imgs / "bad.png"), str(imgs / "b.png")]) != 0
    assert "bad.png" in _err(capsys)
    x = np.full((48, 48, 3), 0.5)
    x[3, 3, 1] = np.nan
    np.save(imgs / "nan.npy", x)
    assert main(["image-metrics", str(imgs / "nan.npy"), str(imgs / "b.png")]) != 0
    e = _err(capsys)
    assert "nan.npy" in e and "NaN" in e


@pytest.fixture
def geo(tmp_path):
    m = trimesh.creation.icosphere(subdivisions=3)
    m.export(tmp_path / "gt.obj")
    np.save(tmp_path / "pts.npy", m.vertices * 1.01)
    np.savetxt(tmp_path / "pts.xyz", m.vertices * 1.01)
    return tmp_path


def test_chamfer_cli(geo, capsys):
    assert main(["chamfer", str(geo / "pts.npy"), str(geo / "gt.obj"), "--samples", "5000", "--seed", "3",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"chamfer", "pred_to_gt", "gt_to_pred", "fscore"} <= set(out)
    assert out["seed"] == 3 and out["samples"] == 5000
    assert out["pred_to_gt"] == pytest.approx(0.01, abs=1e-9)  # vertices scaled by 1.01 from a unit-radius mesh
    assert main(["chamfer", str(geo / "pts.xyz"), str(geo / "gt.obj"), "--samples", "5000", "--seed", "3",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["chamfer"] == pytest.approx(out["chamfer"], abs=1e-9)
    assert main(["chamfer", str(geo / "gt.obj"), str(geo / "gt.obj"), "--samples", "2000"]) == 0
    assert "Chamfer" in capsys.readouterr().out


def test_chamfer_cli_errors(geo, capsys):
    p = np.zeros((10, 3))
    p[2, 1] = np.nan
    np.save(geo / "nan.npy", p)
    assert main(["chamfer", str(geo / "nan.npy"), str(geo / "gt.obj")]) != 0
    e = _err(capsys)
    assert "nan.npy" in e and "NaN" in e
    np.save(geo / "flat.npy", np.zeros((10, 2)))
    assert main(["chamfer", str(geo / "flat.npy"), str(geo / "gt.obj")]) != 0
    assert "flat.npy" in _err(capsys)
    assert main(["chamfer", str(geo / "pts.npy"), str(geo / "pts.npy")]) != 0
    assert "pts.npy" in _err(capsys)
    assert main(["chamfer", str(geo / "missing.ply"), str(geo / "gt.obj")]) != 0
    assert "missing.ply" in _err(capsys)
    (geo / "junk.obj").write_text("this is not an obj\x00\x01")
    assert main(["chamfer", str(geo / "pts.npy"), str(geo / "junk.obj")]) != 0
    assert "junk.obj" in _err(capsys)


def test_library_calls_take_paths(imgs, geo):
    """The Python functions read files as the CLI does: the same figures as with arrays, errors naming the file."""
    from gcdata.imageio import read_rgb_float
    from gceval.metrics import FrameMismatch, chamfer, image_metrics

    by_path = image_metrics(imgs / "a.png", str(imgs / "b.png"))
    by_array = image_metrics(read_rgb_float(imgs / "a.png"), read_rgb_float(imgs / "b.png"))
    assert {k: by_path[k] for k in ("psnr", "ssim", "lpips")} == {k: by_array[k] for k in ("psnr", "ssim", "lpips")}
    with pytest.raises(Exception, match="nothere.png"):
        image_metrics(imgs / "nothere.png", imgs / "b.png")
    m = trimesh.load(geo / "gt.obj")
    a = chamfer(geo / "pts.npy", geo / "gt.obj", samples=3000, seed=1)
    b = chamfer(np.load(geo / "pts.npy"), (m.vertices, m.faces), samples=3000, seed=1)
    assert a["chamfer"] == pytest.approx(b["chamfer"], rel=1e-12)
    # frames that cannot agree: a copy in centimetres, a copy moved away
    np.save(geo / "cm.npy", np.load(geo / "pts.npy") * 100.0)
    np.save(geo / "moved.npy", np.load(geo / "pts.npy") + 5.0)
    for name in ("cm.npy", "moved.npy"):
        with pytest.raises(FrameMismatch, match=name):
            chamfer(geo / name, geo / "gt.obj", samples=1000)
    # a partial prediction in the right frame is scored, not refused
    half = np.load(geo / "pts.npy")
    np.save(geo / "half.npy", half[half[:, 2] > 0])
    assert chamfer(geo / "half.npy", geo / "gt.obj", samples=1000)["pred_to_gt"] == pytest.approx(0.01, abs=1e-9)


def test_image_metrics_of_two_folders(tmp_path, capsys):
    """Same-named images of two folders: a line each and the mean; images without a counterpart and images that
    cannot be scored are named (exit 1), the rest is scored."""
    r = np.random.default_rng(1)
    for d in ("pred/sub", "gt/sub"):
        (tmp_path / d).mkdir(parents=True)
    for name in ("v0.png", "v1.png", "sub/v2.png"):
        g = r.random((40, 40, 3))
        write_png(tmp_path / "gt" / name, g)
        write_png(tmp_path / "pred" / name, np.clip(g + 0.05 * r.standard_normal(g.shape), 0, 1))
    assert main(["image-metrics", str(tmp_path / "pred"), str(tmp_path / "gt")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [x.split()[0] for x in lines] == ["sub/v2.png", "v0.png", "v1.png", "mean"]
    assert main(["image-metrics", str(tmp_path / "pred"), str(tmp_path / "gt"), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["count"] == 3 and not res["failed"] and not res["missing_in_a"] and not res["missing_in_b"]
    for k in ("psnr", "ssim", "lpips"):  # the mean of the single-pair values
        singles = []
        for name in res["images"]:
            assert main(["image-metrics", str(tmp_path / "pred" / name), str(tmp_path / "gt" / name), "--json"]) == 0
            singles.append(json.loads(capsys.readouterr().out)[k])
        assert [res["images"][n][k] for n in res["images"]] == singles
        assert res["mean"][k] == pytest.approx(np.mean(singles), rel=1e-12)
    write_png(tmp_path / "pred" / "extra.png", r.random((40, 40, 3)))
    write_png(tmp_path / "pred" / "v1.png", r.random((30, 40, 3)))  # another size: fails alone
    (tmp_path / "gt" / "v0.png").unlink()
    assert main(["image-metrics", str(tmp_path / "pred"), str(tmp_path / "gt")]) == 1
    cap = capsys.readouterr()
    assert [x.split()[0] for x in cap.out.splitlines()] == ["sub/v2.png", "mean"]
    err = cap.err.splitlines()
    assert len(err) == 3 and "Traceback" not in cap.err
    assert any("FAILED v1.png" in e and "shape" in e for e in err)
    assert any(e.startswith("missing: ") and str(tmp_path / "gt" / "v0.png") in e for e in err)
    assert any(e.startswith("missing: ") and str(tmp_path / "gt" / "extra.png") in e for e in err)
    assert main(["image-metrics", str(tmp_path / "pred"), str(tmp_path / "gt" / "sub" / "v2.png")]) == 2
    assert "not a folder" in _err(capsys)
