"""The evaluation protocol as one object: what is scored where (NerfBaselines' ``EvaluationProtocol`` is the model).

A :class:`Protocol` is data -- its name, description and citation, the input view, and two named view sets (the
reconstruction table's views and the novel-view table's) as angle tables -- and every part of gceval that needs
views asks it: the ground-truth render (its ``view_tables``), the check of a ``--data`` render, scoring
(:func:`gceval.evaluate.protocol_views`), ``precomputed`` and ``command`` (their file names and ``targets.json``),
the contact sheets, the summary and the reports. The conditions under which the views are rendered and scored
(resolution, samples, field of view, background...) are the keys of :class:`gceval.config.ProtocolConfig`, whose
``name`` (flag ``--protocol``) selects the protocol.

Registered protocols: :data:`PROTOCOLS` (``gceval protocols`` lists them). A user's protocol is a YAML file of the
keys below (``gceval run --protocol FILE.yaml``), validated on load, errors naming the key; keys left out keep the
built-in protocol's values::

    name: quick-4x3
    description: 4 reconstruction views at 10 degrees elevation, 3 novel views
    input_view: recon4_000
    reconstruction: {trajectory: recon4, angles: [[0, 10], [90, 10], [180, 10], [270, 10]]}
    nvs: {trajectory: nvs3, angles: [[45, 20], [165, 20], [285, 20]], metrics: [lpips, psnr]}

A table's ``metrics`` (default: all the metric table gives it) choose what it reports: the scorer computes only
those, and the summary, the fingerprint and the reports carry exactly them.

View names are ``TRAJECTORY_NNN`` (``eval12_000``, ...); the input view is one of them, and the method sees its
image and camera only. Angles are degrees (:mod:`gcdata.camera`: azimuth about +Y from the front, elevation up).
"""
from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path

from gcdata.config import Config, ConfigError, key, load_config, to_dict
from gcdata.trajectory import check_trajectories

DEFAULT_PROTOCOL = "garmentcrafter-v1"

# GarmentCrafter's evaluation views (its Table 1 and NVS table)
EVAL12_ANGLES = [(i * 30.0, 0.0 if i % 2 == 0 else 20.0) for i in range(12)]
EVAL6_ANGLES = [(i * 60.0, 20.0) for i in range(6)]


@dataclass
class ViewSet(Config):
    """One table's views: an angle table rendered as the trajectory ``trajectory`` (views TRAJECTORY_NNN)."""

    trajectory: str = key("eval12", help="the views' name in the ground-truth render (views are TRAJECTORY_NNN)")
    angles: list[tuple[float, float]] = key(help="[azimuth, elevation] of each view, degrees",
                                            factory=lambda: list(EVAL12_ANGLES))
    metrics: list[str] | None = key(None, help="the table's metrics: keys of the metric table that report this "
                                               "table (gceval/metrics/table.py); null: every one of them")

    def validate(self) -> None:
        if not self.angles:
            raise ValueError("key 'angles': at least one [azimuth, elevation]")
        bad = [el for _, el in self.angles if not -90.0 < el < 90.0]
        if bad:
            raise ValueError(f"key 'angles': elevations lie in (-90, 90) degrees, got {bad[0]:g}")

    @property
    def names(self) -> list[str]:
        return [f"{self.trajectory}_{i:03d}" for i in range(len(self.angles))]

    def table(self) -> list[dict]:
        """The views as the summary records them: name, azimuth_deg, elevation_deg."""
        return [{"name": n, "azimuth_deg": float(az), "elevation_deg": float(el)}
                for n, (az, el) in zip(self.names, self.angles)]


@dataclass
class Protocol(Config):
    """The protocol's identity and views (the module docstring has the file format)."""

    name: str = key(DEFAULT_PROTOCOL, help="the protocol's name, recorded in every summary and report")
    description: str = key("GarmentCrafter's evaluation: 12 reconstruction views (azimuth every 30 degrees, "
                           "elevation alternating 0 and 20), 6 novel views (20 degrees, azimuth every 60)",
                           help="one line on what it scores")
    citation: str = key("Wang et al., GarmentCrafter: Progressive Novel View Synthesis for Single-View 3D Garment "
                        "Reconstruction and Editing, arXiv:2503.08678 (2025): Table 1 and the novel-view table",
                        help="where the protocol comes from")
    input_view: str = key("eval12_000", help="the view whose image and camera the method is given (one of the "
                                             "views below)")
    reconstruction: ViewSet = key(help="the reconstruction table's views (the method's mesh rendered there)",
                                  factory=ViewSet)
    nvs: ViewSet = key(help="the novel-view table's views (synthesized there, or the mesh rendered)",
                       factory=lambda: ViewSet("eval6", list(EVAL6_ANGLES)))

    def validate(self) -> None:
        if not self.name.strip():
            raise ValueError("key 'name': a protocol needs a name")
        tables = self.view_tables()
        if len(tables) != 2:
            raise ValueError(f"keys 'reconstruction.trajectory' and 'nvs.trajectory': two different names, got "
                             f"{self.reconstruction.trajectory!r} twice")
        try:
            check_trajectories(list(tables), tables)
        except ValueError as e:
            raise ValueError(f"key 'reconstruction.trajectory' or 'nvs.trajectory': {e}") from None
        if self.input_view not in self.view_names():
            raise ValueError(f"key 'input_view': {self.input_view!r} is not one of the protocol's views "
                             f"({self.reconstruction.names[0]}, ...)")
        from .metrics.table import table_keys

        for table, vs in self.view_sets().items():
            if vs.metrics is None:
                continue
            known = table_keys(table)
            bad = [m for m in vs.metrics if m not in known]
            if bad or not vs.metrics or len(set(vs.metrics)) != len(vs.metrics):
                why = (f"{bad[0]!r} is not a metric of the {table} table" if bad else
                       "at least one metric" if not vs.metrics else "a metric named twice")
                raise ValueError(f"key '{table}.metrics': {why} (its metrics: {', '.join(known)})")

    def table_keys(self, table: str) -> tuple[str, ...]:
        """The metrics ``table`` reports under this protocol, in the metric table's order."""
        from .metrics.table import table_keys

        chosen = self.view_sets()[table].metrics
        return tuple(k for k in table_keys(table) if chosen is None or k in chosen)

    def metrics(self) -> dict[str, list[str]]:
        """{table: its metrics} (the summary's ``protocol.metrics``)."""
        return {t: list(self.table_keys(t)) for t in self.view_sets()}

    def view_sets(self) -> dict[str, ViewSet]:
        """{table: its views}: ``reconstruction`` and ``nvs``, in that order."""
        return {"reconstruction": self.reconstruction, "nvs": self.nvs}

    def view_tables(self) -> dict[str, list[tuple[float, float]]]:
        """The render's ``view_tables`` ({trajectory: angles}) that make the protocol's ground truth."""
        return {vs.trajectory: [(float(az), float(el)) for az, el in vs.angles] for vs in self.view_sets().values()}

    def view_names(self) -> list[str]:
        return [n for vs in self.view_sets().values() for n in vs.names]

    def table_of(self, view: str) -> str | None:
        """The table (reconstruction or nvs) a view name belongs to, or None."""
        return next((t for t, vs in self.view_sets().items() if view in vs.names), None)

    def record(self) -> dict:
        """The views as the summary records them (``protocol.views``)."""
        where = "reconstruction" if self.input_view in self.reconstruction.names else "nvs"
        az, el = dict(zip(self.view_sets()[where].names, self.view_sets()[where].angles))[self.input_view]
        return {"input": f"{self.input_view} (azimuth {az:g}, elevation {el:g}): RGBA and camera, nothing else",
                "input_view": self.input_view,
                **{t: vs.table() for t, vs in self.view_sets().items()}}


PROTOCOLS: dict[str, Protocol] = {DEFAULT_PROTOCOL: Protocol()}


@functools.lru_cache(maxsize=16)
def _load_file(path: str, stamp: tuple) -> Protocol:
    return load_config(Protocol, path)


def get_protocol(name: str) -> Protocol:
    """A registered protocol by name, or the protocol of a YAML file (ConfigError naming the file and the key)."""
    if name in PROTOCOLS:
        return PROTOCOLS[name]
    p = Path(name)
    if p.suffix.lower() in (".yaml", ".yml") or p.is_file():
        try:
            st = p.stat()
        except OSError:
            raise ConfigError(f"{p}: protocol file not found") from None
        prot = _load_file(str(p), (st.st_mtime_ns, st.st_size))
        if prot.name in PROTOCOLS and prot != PROTOCOLS[prot.name]:
            raise ConfigError(f"{p}: key 'name': {prot.name!r} is a registered protocol with other views; give "
                              f"this one its own name")
        return prot
    raise ConfigError(f"key 'protocol.name': unknown protocol {name!r}; registered: {', '.join(PROTOCOLS)} (or a "
                      f"protocol YAML file, see `gceval protocols`)")


def protocol_source(name: str) -> dict | None:
    """Where a file protocol came from (path and sha256, for the summary); None for a registered one."""
    if name in PROTOCOLS:
        return None
    p = Path(name)
    return {"file": str(p.resolve()), "sha256": hashlib.sha256(p.read_bytes()).hexdigest()}


def describe_protocols() -> list[str]:
    """`gceval protocols`: one block per registered protocol."""
    out = []
    for name, p in PROTOCOLS.items():
        out.append(f"{name}: {p.description}")
        out.append(f"  input {p.input_view}; reconstruction {p.reconstruction.trajectory} "
                   f"({len(p.reconstruction.angles)} views); nvs {p.nvs.trajectory} ({len(p.nvs.angles)} views)")
        out.append(f"  {p.citation}")
    out.append("A protocol of your own: a YAML file of these keys (gceval/protocol.py), run with --protocol FILE.yaml")
    return out


def protocol_of_summary(summary: dict) -> Protocol:
    """The protocol a run was scored under, rebuilt from its summary's ``protocol`` record (the default protocol for
    a summary without views)."""
    rec = summary.get("protocol") or {}
    views = rec.get("views") or {}
    if not views.get("reconstruction") or not views.get("nvs"):
        return PROTOCOLS[DEFAULT_PROTOCOL]

    from .metrics.table import table_keys

    def view_set(table: str) -> ViewSet:
        items = views[table]
        chosen = (rec.get("metrics") or {}).get(table)
        chosen = [k for k in chosen if k in table_keys(table)] if isinstance(chosen, list) else None
        return ViewSet(items[0]["name"].rsplit("_", 1)[0],
                       [(float(v["azimuth_deg"]), float(v["elevation_deg"])) for v in items],
                       chosen if chosen and tuple(chosen) != table_keys(table) else None)

    recon, nvs = view_set("reconstruction"), view_set("nvs")
    input_view = rec.get("input_view") or str(views.get("input") or "").split(" ")[0] or recon.names[0]
    name = rec.get("name") or DEFAULT_PROTOCOL
    known = PROTOCOLS.get(name)
    if known is not None and known.reconstruction == recon and known.nvs == nvs and known.input_view == input_view:
        return known
    return Protocol(name=name, description=rec.get("description") or "", citation=rec.get("citation") or "",
                    input_view=input_view, reconstruction=recon, nvs=nvs)


__all__ = ["Protocol", "ViewSet", "PROTOCOLS", "DEFAULT_PROTOCOL", "get_protocol", "protocol_source",
           "protocol_of_summary", "describe_protocols", "EVAL12_ANGLES", "EVAL6_ANGLES", "to_dict"]
