"""The shape of the package: layers, packaged configs, flags derived from the configs, and a wheel that works."""
from __future__ import annotations

import ast
import dataclasses
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from conftest import ROOT


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def test_gcdata_never_imports_gceval():
    """gceval depends on gcdata, never the reverse (checked on every module, imports inside functions included)."""
    offenders = {str(p.relative_to(ROOT)): sorted(m for m in _imports(p) if m.split(".")[0] == "gceval")
                 for p in (ROOT / "gcdata").rglob("*.py")}
    offenders = {k: v for k, v in offenders.items() if v}
    assert not offenders, offenders
    # and the check sees imports at all: gceval does import gcdata
    assert any(m.split(".")[0] == "gcdata" for p in (ROOT / "gceval").rglob("*.py") for m in _imports(p))


def test_configs_folder_is_written_from_the_dataclasses():
    """configs/ (what users read and copy) holds exactly what `PROG config NAME` prints, written from each config's
    dataclass, where the default is set once (scripts/write_configs.py rewrites it after a key changes)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("write_configs", ROOT / "scripts" / "write_configs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    want = mod.config_files()
    have = {p.name: p.read_text(encoding="utf-8") for p in (ROOT / "configs").glob("*.yaml")}
    assert want and have.keys() == want.keys()
    for name in want:
        assert have[name] == want[name], f"configs/{name} is stale: run scripts/write_configs.py"


def _config_classes():
    from gcdata.cli import CONFIGS
    from gceval.cli import CONFIGS as EVAL_CONFIGS

    return list(CONFIGS.values()) + list(EVAL_CONFIGS.values())


@pytest.mark.parametrize("cls", _config_classes(), ids=lambda c: c.__name__)
def test_every_key_has_a_flag_that_sets_it(cls):
    """Flags come from the config dataclass: each key has one, and parsing it reaches that key."""
    import argparse

    from gcdata.config import add_config_flags, config_flags, load_config, overrides_from_args

    flags = config_flags(cls)

    dotted = {d for _, d, _, _ in flags}

    def leaf_keys(obj, prefix=""):
        out = set()
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if not f.metadata.get("cli", True):  # declared YAML-only (key(..., cli=False)): a mapping, no flag
                assert "YAML only" in f.metadata["help"], f"{prefix}{f.name}: a YAML-only key says so in its help"
                continue
            out |= leaf_keys(v, f"{prefix}{f.name}.") if dataclasses.is_dataclass(v) else {prefix + f.name}
        return out

    assert leaf_keys(cls()) == dotted, leaf_keys(cls()) ^ dotted
    p = argparse.ArgumentParser()
    add_config_flags(p, cls)
    bools = [(flag, d) for flag, d, tp, _ in flags if tp is bool]
    flag, d = bools[0]
    args = p.parse_args([flag.replace("--", "--no-", 1)])
    cfg = load_config(cls, None, overrides_from_args(args, cls))
    obj = cfg
    for part in d.split("."):
        obj = getattr(obj, part)
    assert obj is False


@pytest.mark.slow  # a fresh venv and the wheel's dependencies: ~40 s (make test-slow; CI)
def test_wheel_installs_and_runs_from_an_unrelated_directory(tmp_path):
    """Build the wheel, install it (no editable install) into a fresh venv, and run `gcdata render --samples`,
    `gcdata simulate` and `gceval image-metrics` from a directory that is not the checkout.

    The fresh venv reaches the already-installed dependencies through a .pth file (no network); the package itself
    comes only from the wheel (checked). `.ci/run` additionally installs the wheel with its declared dependencies."""
    dist = tmp_path / "dist"
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(dist),
                        str(ROOT)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    wheel = next(dist.glob("*.whl"))
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    (Path(site) / "deps_from_project_venv.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    run = lambda *cmd: subprocess.run([str(venv / "bin" / cmd[0]), *cmd[1:]], cwd=work, env=env, capture_output=True,
                                      text=True)
    where = subprocess.run([str(py), "-c", "import gcdata, gceval; print(gcdata.__file__); print(gceval.__file__)"],
                           cwd=work, env=env, capture_output=True, text=True, check=True).stdout.split()
    assert all(w.startswith(str(venv)) for w in where), where
    code = "from gceval.metrics.lpips import load_weights; print(load_weights()['path'])"
    weights = subprocess.run([str(py), "-c", code], cwd=work, env=env, capture_output=True, text=True,
                             check=True).stdout.strip()
    assert weights.startswith(str(venv)), weights  # the LPIPS weights come from the wheel itself
    r = run("gcdata", "render", "--samples", "assets", "render", "--resolution", "48", "--spp", "2",
            "--trajectories", "zigzag", "random", "--random-views", "1", "--quiet")
    assert r.returncode == 0, r.stdout + r.stderr
    r = run("gcdata", "simulate", "render", "pairs", "--random-views", "1", "--report-samples", "2000", "--quiet")
    assert r.returncode == 0 and "4 simulated" in r.stdout, r.stdout + r.stderr
    assert "chamfer" in r.stdout
    r = run("gceval", "image-metrics", "render/tshirt/rgb/zigzag_000.png", "render/tshirt_glb/rgb/zigzag_000.png")
    assert r.returncode == 0 and "PSNR" in r.stdout, r.stdout + r.stderr
    r = run("gcdata", "config", "render")
    assert r.returncode == 0 and "resolution: 512" in r.stdout
    r = run("gceval", "run", "--method", "mirror", "--resolution", "48", "--spp", "2", "--chamfer-samples", "2000",
            "--quiet")
    assert r.returncode == 0 and "mirror over 4 assets" in r.stdout, r.stdout + r.stderr
    assert (work / "results" / "mirror" / "summary.json").is_file()
    r = run("gceval", "leaderboard", "results", "--out", "rep")  # the report's package data: schema, template, three.js
    assert r.returncode == 0 and 'type="importmap"' in (work / "rep" / "leaderboard.html").read_text(), r.stdout + r.stderr
    # the shipped learned completers come with the wheel and load there (onnxruntime, no torch needed)
    r = subprocess.run([str(py), "-c", "from gceval.completers.learned import WEIGHTS_DIR, load_model; "
                        "print(WEIGHTS_DIR, load_model('f_img').size, load_model('f_depth').size)"],
                       cwd=work, env=env, capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith(str(venv)), r.stdout + r.stderr


def test_top_level_exports_are_lazy_and_versions_agree():
    """``from gcdata import render_dataset, simulate_dataset, PairDataset`` and ``from gceval import run_eval,
    image_metrics, chamfer`` work, while a bare ``import gcdata, gceval`` loads none of them (no Mitsuba); the
    versions (``__version__``, the installed metadata, pyproject, ``--version``) agree."""
    import tomllib

    code = """
import sys
import gcdata, gceval
heavy = sorted(m for m in sys.modules if m.split(".")[0] in ("mitsuba", "drjit", "trimesh", "numpy")
               or m.startswith(("gcdata.", "gceval.")) and m != "gcdata.lazy")
print(heavy)
from gcdata import render_dataset, simulate_dataset, PairDataset
from gceval import run_eval, image_metrics, chamfer
import gcdata.render.job, gcdata.simulate.job, gcdata.dataset, gceval.run, gceval.metrics
assert render_dataset is gcdata.render.job.render_dataset and simulate_dataset is gcdata.simulate.job.simulate_dataset
assert PairDataset is gcdata.dataset.PairDataset and run_eval is gceval.run.run_eval
assert image_metrics is gceval.metrics.image_metrics and chamfer is gceval.metrics.chamfer
assert {"render_dataset", "PairDataset"} <= set(dir(gcdata)) and "run_eval" in dir(gceval)
try:
    gcdata.no_such_thing
except AttributeError as e:
    print(e)
"""
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == ["[]", "module 'gcdata' has no attribute 'no_such_thing'"]
    from importlib.metadata import version

    import gcdata
    import gceval

    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert gcdata.__version__ == gceval.__version__ == version("garmentcrafter-toolkit") == declared
    for prog in ("gcdata", "gceval"):
        r = subprocess.run([sys.executable, "-m", f"{prog}.cli", "--version"], capture_output=True, text=True)
        assert r.returncode == 0 and r.stdout.strip() == f"{prog} (garmentcrafter-toolkit) {declared}", r.stdout


def test_license_and_citation():
    import tomllib

    import yaml

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == {"text": "MIT"}
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "GarmentCrafter toolkit authors" in text
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"] == "1.2.0" and cff["version"] == project["version"] and cff["license"] == "MIT"
    paper = cff["preferred-citation"]
    assert paper["title"].startswith("GarmentCrafter: Progressive Novel View Synthesis") and paper["year"] == 2025
    assert [a["family-names"] for a in paper["authors"]][:3] == ["Wang", "Zhang", "Frazão"]
