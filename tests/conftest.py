"""Shared fixtures: the outside test assets (../shared) and small renders of them, made once per session."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = (ROOT / ".." / "shared").resolve()
ASSETS = SHARED / "assets"
REFERENCE = SHARED / "reference"


def shared_assets() -> list[dict]:
    """Entries of ../shared/assets/index.json (empty list if the folder is missing)."""
    index = ASSETS / "index.json"
    if not index.is_file():
        return []
    return json.loads(index.read_text())


def require_shared() -> None:
    if not (ASSETS / "index.json").is_file():
        pytest.skip(f"shared test assets not found at {ASSETS} (expected ../shared/assets beside the project)")


def children(pid: int) -> list[int]:
    """Process ids whose parent is ``pid`` (Linux, from /proc)."""
    import os

    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d))
    return out


def tree_bytes(root: Path, meta_drop: tuple = ("timings",), skip: tuple = ()) -> dict[str, bytes]:
    """Every file under ``root`` by relative path; ``meta.json`` without the fields in ``meta_drop`` (dotted keys
    reach nested ones, e.g. ``source.given``), files named in ``skip`` left out."""
    import json as _json

    out = {}
    for p in sorted(Path(root).rglob("*")):
        if not p.is_file() or p.name in skip:
            continue
        data = p.read_bytes()
        if p.name == "meta.json":
            meta = _json.loads(data)
            for k in meta_drop:
                head, _, rest = k.partition(".")
                if rest and isinstance(meta.get(head), dict):
                    meta[head].pop(rest, None)
                else:
                    meta.pop(k, None)
            data = _json.dumps(meta, sort_keys=True).encode()
        out[str(p.relative_to(root))] = data
    return out


SMALL = {"resolution": 128, "spp": 4, "random_views": 2}


@pytest.fixture(scope="session")
def small_render_dir(tmp_path_factory):
    """Every shared asset rendered once at 128 px, 4 spp (zigzag + 2 random views)."""
    require_shared()
    from gcdata.render import load_render_config, render_dataset

    out = tmp_path_factory.mktemp("render_small")
    cfg = load_render_config(None, SMALL)
    summary = render_dataset([ASSETS], out, cfg, show_progress=False)
    assert summary.ok, summary.text()
    return out


def pytest_collection_modifyitems(config, items):
    """Tests on the 512 px simulation of every shared asset (the simulator's goals: warp geometry, CVCS, coverage,
    edits) take ~4 minutes together: they join the ``slow`` set, which `make test` leaves out and `make test-slow`
    (and so CI) runs."""
    for item in items:
        if "gt_512" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.slow)
