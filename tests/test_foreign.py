"""Foreign outputs: a copy of a method's outputs under a similarity transform (scales 0.3 and 3, an arbitrary
rotation and a Z-up one, offsets) scores as the untransformed outputs with --align similarity and is refused with
the hint without it; --frame applies a known 4x4; the `command` method runs mirror through the public API in another
venv's Python and scores exactly as --method mirror, a hanging or crashing command fails its asset alone; hostile
outputs (NaN, empty, 0 or 1 points, symlinks out, 5 million faces, a partial nvs/, a missing texture) fail by name."""
from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from gceval.cli import main

SMALL = ["--resolution", "64", "--spp", "4", "--chamfer-samples", "4000", "--albedo-samples", "2", "--quiet"]
ASSETS = ["trousers", "tshirt_glb"]
METHOD_VENV = ROOT / "build" / "method-venv"


def _run(out, *args, capsys=None, only=None):
    """A run on the fixture's ground truth (``only``: these assets, through a splits.json)."""
    split = "none"
    if only:
        from gcdata.splits import SCHEMA

        split = out / f"only_{'_'.join(only)}.json"
        split.write_text(json.dumps({"schema": SCHEMA, "splits": {"train": [], "val": [], "test": list(only)}}))
    rc = main(["run", "--out", str(out), *SMALL, "--split", str(split), "--data", str(out / "ground_truth"),
               *map(str, args)])
    return rc, (capsys.readouterr() if capsys is not None else None)


def _summary(out, name):
    return json.loads((out / name / "summary.json").read_text())


@pytest.fixture(scope="module")
def mirror(tmp_path_factory):
    """mirror on two embedded samples at 64 px; its ground truth is reused by every run here (--data)."""
    from gcdata.samples import write_samples

    out = tmp_path_factory.mktemp("foreign")
    write_samples(out / "assets", names=ASSETS)
    protocol = [a for a in SMALL if a not in ("--quiet",)]
    assert main(["benchmark", "create", str(out / "assets"), "--name", "two", "--out", str(out / "two.json"),
                 *protocol]) == 0  # the test set, checked by the run
    assert main(["run", "--method", "mirror", "--assets", str(out / "assets"), "--out", str(out), *SMALL,
                 "--split", "none", "--benchmark", str(out / "two.json")]) == 0
    return out


def test_a_run_on_a_manifest_records_it(mirror):
    import hashlib

    b = _summary(mirror, "mirror")["benchmark"]
    assert b["name"] == "two" and b["sha256"] == hashlib.sha256((mirror / "two.json").read_bytes()).hexdigest()


def _similarity(scale, rot, offset):
    m = np.eye(4)
    m[:3, :3] = scale * rot
    m[:3, 3] = offset
    return m


def _transformed_copy(src: Path, dst: Path, mats: dict) -> None:
    import trimesh

    from gcdata.camera import transform_points
    from gcdata.exchange.ply import read_point_cloud_attributes, write_point_cloud

    for aid, m in mats.items():
        (dst / aid).mkdir(parents=True)
        a = read_point_cloud_attributes(src / aid / "points.ply")
        write_point_cloud(dst / aid / "points.ply", transform_points(m, a["xyz"]), a.get("rgb"))
        mesh = trimesh.load(src / aid / "mesh.ply", process=False)
        mesh.apply_transform(m)
        mesh.export(dst / aid / "mesh.ply")


@pytest.mark.slow  # make test-slow (CI): keeps make test under 10 minutes
def test_similarity_alignment_scores_as_the_untransformed_outputs(mirror, capsys):
    from scipy.spatial.transform import Rotation

    z_up = Rotation.from_euler("x", 90, degrees=True).as_matrix() @ Rotation.from_euler("y", 37,
                                                                                           degrees=True).as_matrix()
    mats = {"trousers": _similarity(0.3, Rotation.random(random_state=4).as_matrix(), [3.0, -2.0, 5.0]),
            "tshirt_glb": _similarity(3.0, z_up, [-4.0, 1.5, 2.0])}
    _transformed_copy(mirror / "mirror", mirror / "xf", mats)
    rc, cap = _run(mirror, "--method", "precomputed", "--pred", mirror / "xf", capsys=capsys)
    assert rc == 1 and cap.out.count("not in the toolkit's normalised frame") == 2, cap.out
    assert "pass --align similarity" in cap.out and "Traceback" not in cap.out + cap.err
    rc, _ = _run(mirror, "--method", "precomputed", "--pred", mirror / "xf", "--align", "similarity")
    assert rc == 0
    rc, _ = _run(mirror, "--method", "precomputed", "--pred", mirror / "mirror", "--align", "similarity",
                 "--name", "mirror-aligned")
    assert rc == 0
    got, ref, plain = (_summary(mirror, n) for n in ("precomputed-xf-aligned", "mirror-aligned", "mirror"))
    assert got["alignment"]["mode"] == "similarity" and got["alignment"]["label"] == "aligned to the ground truth"
    assert plain["alignment"]["mode"] == "none"
    for aid in ASSETS:
        g, r = got["assets"][aid], ref["assets"][aid]
        print(aid, "chamfer", g["reconstruction"]["chamfer"], r["reconstruction"]["chamfer"], "unaligned",
              plain["assets"][aid]["reconstruction"]["chamfer"], "psnr", g["reconstruction"]["psnr"],
              r["reconstruction"]["psnr"], "nvs", g["nvs"]["psnr"], r["nvs"]["psnr"])
        assert abs(g["reconstruction"]["chamfer"] / r["reconstruction"]["chamfer"] - 1) < 0.02
        assert abs(g["reconstruction"]["psnr"] - r["reconstruction"]["psnr"]) < 0.2
        assert abs(g["nvs"]["psnr"] - r["nvs"]["psnr"]) < 0.2
        # the recorded transform undoes the copy's: their product is the untransformed outputs' alignment
        both = np.array(g["alignment"]["matrix"]) @ mats[aid]
        assert np.allclose(both, np.array(r["alignment"]["matrix"]), atol=0.03)
    # what was scored is written, in the ground truth's frame: the same Chamfer from the files
    from gcdata.layout.render import AssetDir
    from gcdata.seeding import asset_rng
    from gceval.metrics import chamfer

    for aid in ASSETS:
        key = AssetDir(mirror / "ground_truth" / aid).meta()["seeding"]["asset_key"]
        files = chamfer(mirror / "precomputed-xf-aligned" / aid / "points.ply", mirror / "ground_truth" / aid, 4000,
                        asset_rng(0, key, "chamfer"))
        assert files["chamfer"] == got["assets"][aid]["reconstruction"]["chamfer"]
        assert (mirror / "precomputed-xf-aligned" / aid / "mesh.glb").is_file()


def test_frame_file_applies_a_known_matrix(mirror, tmp_path):
    from scipy.spatial.transform import Rotation

    m = _similarity(2.0, Rotation.from_euler("x", -90, degrees=True).as_matrix(), [0.0, 0.0, 1.0])
    _transformed_copy(mirror / "mirror", tmp_path / "zup", {a: m for a in ASSETS})
    frame = tmp_path / "frame.json"
    frame.write_text(json.dumps({"matrix": np.linalg.inv(m).tolist()}))
    rc, _ = _run(mirror, "--method", "precomputed", "--pred", tmp_path / "zup", "--frame", frame, "--name", "framed",
                 only=["tshirt_glb"])
    assert rc == 0
    s, ref = _summary(mirror, "framed"), _summary(mirror, "mirror")
    assert s["alignment"]["mode"] == "none" and s["alignment"]["frame"]["sha256"]
    for aid in ["tshirt_glb"]:
        assert s["assets"][aid]["reconstruction"]["chamfer"] == pytest.approx(
            ref["assets"][aid]["reconstruction"]["chamfer"], rel=1e-3)
        assert s["assets"][aid]["reconstruction"]["psnr"] == pytest.approx(
            ref["assets"][aid]["reconstruction"]["psnr"], abs=0.05)


def _method_python() -> Path:
    py = METHOD_VENV / "bin" / "python"
    if not py.is_file():
        pytest.skip(f"{METHOD_VENV} missing: make it with tests/make_method_env.sh (`make method-env`; `make test` "
                    "does it first)")
    return py


def test_command_in_another_venv_scores_exactly_as_mirror_and_a_hang_fails_alone(mirror, capsys):
    py = _method_python()
    script = ROOT / "examples" / "mirror_command.py"
    cmd = f"bash -c 'if [ \"$2\" = trousers ]; then echo started; sleep 60; fi; exec {py} {script} \"$0\" \"$1\"' " \
          "{input} {output} {asset}"
    rc, cap = _run(mirror, "--method", "command", "--command", cmd, "--command-env", f"PYTHONPATH={ROOT}",
                   "--method-timeout-s", "6", "--name", "cmd", capsys=capsys)
    assert rc == 1 and "FAILED trousers" in cap.out and "longer than 6 s" in cap.out and "started" in cap.out, cap.out
    s, ref = _summary(mirror, "cmd"), _summary(mirror, "mirror")
    assert list(s["assets"]) == ["tshirt_glb"] and list(s["failed"]) == ["trousers"]
    a, b = s["assets"]["tshirt_glb"], ref["assets"]["tshirt_glb"]
    assert a["reconstruction"] == {**b["reconstruction"], "rendered_from": "mesh.ply"} or \
        a["reconstruction"]["per_view"] == b["reconstruction"]["per_view"]
    assert a["reconstruction"]["chamfer_detail"] == b["reconstruction"]["chamfer_detail"]
    assert a["nvs"]["per_view"] == b["nvs"]["per_view"]
    log = mirror / "cmd" / "tshirt_glb" / "work" / "command.log"
    assert str(METHOD_VENV) in log.read_text()  # it ran in the other environment
    inp = json.loads((mirror / "cmd" / "tshirt_glb" / "work" / "input" / "camera.json").read_text())
    assert {"c2w_opencv", "c2w_opengl", "K", "intrinsics"} <= set(inp)
    targets = json.loads((mirror / "cmd" / "tshirt_glb" / "work" / "input" / "targets.json").read_text())
    assert len(targets["reconstruction"]) == 12 and len(targets["nvs"]) == 6


def test_a_crashing_command_fails_alone_and_names_its_log(mirror, capsys):
    cmd = f"{sys.executable} -c \"import sys, shutil; a = sys.argv[3]; sys.exit(print('boom in', a) or 3) " \
          f"if a == 'trousers' else [shutil.copy(f'{mirror}/mirror/{{a}}/mesh.ply', sys.argv[2])]\" " \
          "{input} {output} {asset}"
    rc, cap = _run(mirror, "--method", "command", "--command", cmd, "--name", "crash", capsys=capsys,
                   only=["trousers"])
    s = _summary(mirror, "crash")
    assert rc == 1 and list(s["failed"]) == ["trousers"] and "Traceback" not in cap.err, cap.out
    why = s["failed"]["trousers"]
    assert "exited with status 3" in why and "crash/trousers/work/command.log" in why and "boom in trousers" in why


def _write_ply_mesh(path: Path, v: np.ndarray, f: np.ndarray) -> None:
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(v)}\nproperty float x\nproperty float y\n"
            f"property float z\nelement face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n")
    rec = np.empty(len(f), dtype=[("n", "u1"), ("i", "<i4", 3)])
    rec["n"], rec["i"] = 3, f
    path.write_bytes(head.encode() + v.astype("<f4").tobytes() + rec.tobytes())


def test_hostile_outputs_fail_by_name(mirror, tmp_path, capsys):
    from gceval.evaluate import MethodError
    from gceval.methods.precomputed import OutputFolder

    pred = tmp_path / "pred"
    cases = {}

    def folder(name):
        d = pred / name
        d.mkdir(parents=True)
        return d

    d = folder("nan")
    _write_ply_mesh(d / "points.ply", np.array([[0, 0, 0], [np.nan, 0, 0], [1, 0, 0], [0, 1, 0.]]), np.zeros((0, 3)))
    cases["nan"] = "1 of 4 points with NaN"
    for n in (0, 1):
        d = folder(f"pts{n}")
        _write_ply_mesh(d / "points.ply", np.zeros((n, 3)), np.zeros((0, 3)))
        cases[f"pts{n}"] = f"{n} point{'s' if n != 1 else ''}; at least 4"
    d = folder("link")
    (tmp_path / "outside.ply").write_bytes((mirror / "mirror" / "trousers" / "mesh.ply").read_bytes())
    (d / "mesh.ply").symlink_to(tmp_path / "outside.ply")
    cases["link"] = "outside"
    d = folder("huge")  # 5 million faces: refused from the header, before anything is loaded
    n = 1600
    g = np.stack(np.meshgrid(np.arange(n), np.arange(n)), -1).reshape(-1, 2)
    v = np.concatenate([g / n, np.zeros((len(g), 1))], 1)
    i = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None]).ravel()
    f = np.concatenate([np.stack([i, i + 1, i + n], 1), np.stack([i + 1, i + n + 1, i + n], 1)])[:5_000_000]
    _write_ply_mesh(d / "mesh.ply", v, f)
    cases["huge"] = "5,000,000 faces, more than the 2,000,000"
    d = folder("partial")
    shutil.copy(mirror / "mirror" / "trousers" / "mesh.ply", d / "mesh.ply")
    (d / "nvs").mkdir()
    for k in range(3):
        shutil.copy(mirror / "mirror" / "trousers" / "renders" / f"eval6_{k:03d}.png", d / "nvs" / f"eval6_{k:03d}.png")
    cases["partial"] = "3 of the 6 protocol views (missing eval6_003.png, eval6_004.png, eval6_005.png)"
    for name, reason in cases.items():
        o = OutputFolder(pred / name, pred, 2_000_000)
        with pytest.raises(MethodError, match=None) as e:
            o.reconstruction()
            o.nvs_kind()
        assert reason in str(e.value) and str(pred / name) in str(e.value), (name, str(e.value))
    # through a run: an empty mesh and a symlink out fail by name, no traceback
    run = tmp_path / "run"
    folder_ = run / "trousers"
    folder_.mkdir(parents=True)
    (folder_ / "mesh.obj").write_text("")
    (run / "tshirt_glb").mkdir()
    (run / "tshirt_glb" / "points.ply").symlink_to(mirror / "mirror" / "tshirt_glb" / "points.ply")
    rc, cap = _run(mirror, "--method", "precomputed", "--pred", run, capsys=capsys)
    assert rc == 1 and "Traceback" not in cap.out + cap.err
    s = _summary(mirror, "precomputed-run")
    assert "mesh.obj: empty file" in s["failed"]["trousers"]
    assert "outside" in s["failed"]["tshirt_glb"] and "refused" in s["failed"]["tshirt_glb"]


def test_missing_texture_of_a_precomputed_mesh_is_recorded(mirror, tmp_path, capsys):
    pred = tmp_path / "tex"
    (pred / "trousers").mkdir(parents=True)
    shutil.copy(mirror / "mirror" / "trousers" / "points.ply", pred / "trousers" / "points.ply")
    (pred / "trousers" / "mesh.obj").write_text(
        "mtllib m.mtl\nusemtl cloth\nv -0.3 -0.4 0\nv 0.3 -0.4 0\nv 0 0.4 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    (pred / "trousers" / "m.mtl").write_text("newmtl cloth\nKd 1 1 1\nmap_Kd gone.png\n")
    rc, cap = _run(mirror, "--method", "precomputed", "--pred", pred, capsys=capsys, only=["trousers"])
    assert rc == 0, cap.out
    s = _summary(mirror, "precomputed-tex")
    probs = s["assets"]["trousers"]["texture_problems"]
    assert probs and "gone.png" in probs[0]["file"] and "not found" in probs[0]["reason"]
    assert "gone.png" in cap.out  # named as a warning, as render does


def test_nvs_at_the_methods_own_cameras(mirror, tmp_path, capsys):
    """Views at cameras of the method's choosing (nvs/cameras.json, OpenGL axes here) are scored against the ground
    truth rendered there: at the protocol's own eval6 cameras they score as the protocol's views do (up to the
    ground truth's render noise at 4 spp), and the results say where they came from."""
    from gcdata.camera import opencv_to_opengl
    from gcdata.layout.render import AssetDir

    aid = "tshirt_glb"
    views = {v.name: v for v in AssetDir(mirror / "ground_truth" / aid).views()}
    d = tmp_path / "own" / aid
    (d / "nvs").mkdir(parents=True)
    shutil.copy(mirror / "mirror" / aid / "mesh.ply", d / "mesh.ply")
    entries = []
    for k, name in enumerate(["eval6_001", "eval6_004"]):
        shutil.copy(mirror / "mirror" / aid / "renders" / f"{name}.png", d / "nvs" / f"mine{k}.png")
        cam = views[name].camera
        entries.append({"file": f"mine{k}.png", "c2w": opencv_to_opengl(cam.c2w).tolist(),
                        "intrinsics": cam.intrinsics.to_dict()})
    (d / "nvs" / "cameras.json").write_text(json.dumps({"convention": "opengl", "views": entries}))
    rc, cap = _run(mirror, "--method", "precomputed", "--pred", tmp_path / "own", only=[aid], capsys=capsys)
    assert rc == 0, cap.out
    s, ref = _summary(mirror, "precomputed-own"), _summary(mirror, "mirror")
    nvs = s["assets"][aid]["nvs"]
    assert nvs["source"].startswith("synthesized at the method's own cameras") and sorted(nvs["per_view"]) == \
        ["mine0", "mine1"] and s["alignment"]["nvs_at_method_cameras"] == [aid]
    for k, name in enumerate(["eval6_001", "eval6_004"]):
        assert abs(nvs["per_view"][f"mine{k}"]["psnr"] - ref["assets"][aid]["nvs"]["per_view"][name]["psnr"]) < 0.5
    assert (mirror / "precomputed-own" / aid / "nvs_gt" / "mine0.png").is_file()
    # a camera that is not rigid is refused by name
    entries[1]["c2w"][0][0] = 2.0
    (d / "nvs" / "cameras.json").write_text(json.dumps({"convention": "opengl", "views": entries}))
    rc, cap = _run(mirror, "--method", "precomputed", "--pred", tmp_path / "own", "--name", "own-bad", only=[aid],
                   capsys=capsys)
    assert rc == 1 and "views[1]: c2w must be a finite rigid 4x4" in _summary(mirror, "own-bad")["failed"][aid]


def test_nan_vertices_of_a_mesh_fail_by_name(mirror, tmp_path, capsys):
    pred = tmp_path / "p"
    (pred / "trousers").mkdir(parents=True)
    (pred / "trousers" / "mesh.obj").write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    rc, cap = _run(mirror, "--method", "precomputed", "--pred", pred, only=["trousers"], capsys=capsys)
    why = _summary(mirror, "precomputed-p")["failed"]["trousers"]
    assert rc == 1 and "mesh.obj: 1 vertices with NaN or infinite coordinates" in why and "Traceback" not in cap.err


def test_a_command_output_linking_out_of_its_folder_is_refused(mirror, tmp_path, capsys):
    outside = tmp_path / "elsewhere.ply"
    outside.write_bytes((mirror / "mirror" / "trousers" / "mesh.ply").read_bytes())
    rc, cap = _run(mirror, "--method", "command", "--command", f"ln -s {outside} {{output}}/mesh.ply",
                   "--name", "linker", only=["trousers"], capsys=capsys)
    why = _summary(mirror, "linker")["failed"]["trousers"]
    assert rc == 1 and f"resolves to {outside}" in why and "refused" in why and "command.log" in why
