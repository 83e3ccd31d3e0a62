"""Test-set manifests for the benchmark (``gceval benchmark create``, ``gceval run --benchmark``): the files of a
test set (:mod:`gcdata.manifest`) and the protocol it is scored under. A run on a manifest checks every file
before scoring (a missing, extra or changed file is refused by name) and records the manifest's name and sha256 in
``summary.json``; ``gceval leaderboard`` ranks runs on one manifest together and flags the others.

The embedded samples have a built-in manifest (``--benchmark samples``: ``gceval/benchmarks/samples.json``, made
by ``gceval benchmark create`` from ``gcdata samples`` with the default protocol; a test checks it is current).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from gcdata.config import key
from gcdata.errors import ConfigError
from gcdata.imageio import write_bytes_atomic
from gcdata.manifest import ManifestError, build_manifest, manifest_bytes, read_manifest, verify

from .config import ProtocolConfig

BUILTIN = {"samples": Path(__file__).resolve().parent / "benchmarks" / "samples.json"}


@dataclass
class BenchmarkConfig:
    """Keys of `gceval benchmark create` (each flag sets one)."""

    name: str = key("benchmark", help="the test set's name, recorded in every run's summary")
    out: str | None = key(None, help="the manifest file to write (default: NAME.json)")
    licence: str | None = key(None, help="licence of the test set (SPDX id or text), when no LICENSE file says it")
    attribution: str | None = key(None, help="who made the assets and where they come from")
    base_url: str | None = key(None, help="URL the folder is served under: each file gets BASE_URL/PATH, for "
                                          "`gcdata fetch`")
    protocol: ProtocolConfig = key(help="the protocol the test set is scored under", factory=ProtocolConfig)

    def validate(self) -> None:
        if not self.name.strip():
            raise ValueError("key 'name': must not be empty")


def protocol_record(protocol: ProtocolConfig) -> dict:
    return {"name": protocol.definition().name, **protocol.settings()}


def create_benchmark(assets: str | Path, cfg: BenchmarkConfig) -> tuple[Path, dict]:
    """Write the manifest of the folder ``assets`` under ``cfg.protocol``; returns (path, manifest)."""
    doc = build_manifest(assets, cfg.name, protocol_record(cfg.protocol), cfg.licence, cfg.attribution,
                         cfg.base_url)
    out = Path(cfg.out or f"{cfg.name}.json")
    if out.resolve().is_relative_to(Path(assets).resolve()):
        raise ConfigError(f"key 'out': {out} is inside the test set {assets}; write the manifest elsewhere")
    write_bytes_atomic(out, manifest_bytes(doc))
    return out, doc


def manifest_path(spec: str) -> Path:
    """A manifest file, or the name of a built-in one (``samples``)."""
    if spec in BUILTIN:
        return BUILTIN[spec]
    p = Path(spec)
    if not p.is_file():
        raise ConfigError(f"key 'benchmark': {p}: no such manifest (a file from `gceval benchmark create`, or one "
                          f"of the built-in: {', '.join(BUILTIN)})")
    return p


def check_benchmark(spec: str, assets: Path, protocol: ProtocolConfig) -> dict:
    """Check the test set ``assets`` and the run's protocol against the manifest; returns the summary's record
    ``{name, sha256, file}``. ManifestError naming every file that differs, or the protocol keys that do."""
    path = manifest_path(spec)
    doc, sha = read_manifest(path)
    verify(doc, assets, str(path))
    want = doc.get("protocol")
    if want:
        have = protocol_record(protocol)
        diff = [f"{k}: run {have.get(k)!r}, manifest {v!r}" for k, v in sorted(want.items()) if have.get(k) != v]
        if diff:
            raise ManifestError(f"{path}: the run's protocol is not the manifest's ({'; '.join(diff)})")
    return {"name": doc.get("name"), "sha256": sha, "file": str(path.resolve())}
