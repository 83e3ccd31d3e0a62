"""Camera trajectories: zigzag (GarmentCrafter's progressive order), circular, random, and named angle tables.

Every trajectory is a list of :class:`gcdata.views.View` on a :class:`gcdata.views.Rig` (angles in degrees, see
:mod:`gcdata.camera` for the convention). Random views draw from a ``numpy.random.Generator`` passed in
explicitly, and the drawn angles are part of the views, so they are recorded with the cameras. A named angle table
(``tables``: {name: [(azimuth, elevation), ...]}) is a trajectory too: an evaluation protocol's view sets are tables
that the protocol owns (:mod:`gceval.protocol`) and hands to the render (the render key ``view_tables``).
"""
from __future__ import annotations

from typing import Literal

import numpy as np

from .views import Rig, View

TRAJECTORIES = ("zigzag", "circular", "random")  # built in; any other name is a table of angles
#: the trajectories a progressive loop follows (`gcdata simulate` and the `ours` method: key trajectory)
LoopTrajectory = Literal["zigzag", "circular"]


def _views(rig: Rig, trajectory: str, angles: list[tuple[float, float]]) -> list[View]:
    return [View(f"{trajectory}_{i:03d}", trajectory, i, float(az), float(el), rig.camera(float(az), float(el)))
            for i, (az, el) in enumerate(angles)]


def zigzag_azimuths(step_deg: float = 60.0) -> list[float]:
    """0, +step, -step, +2 step, -2 step, ... until the two sides meet; closes at 180 when step divides it."""
    if not (0.0 < step_deg <= 180.0):
        raise ValueError(f"zigzag step must be in (0, 180] degrees, got {step_deg}")
    out = [0.0]
    k = 1
    while k * step_deg < 180.0 - 1e-9:
        out += [k * step_deg, -k * step_deg]
        k += 1
    out.append(180.0)
    return out


def circular_azimuths(step_deg: float = 60.0) -> list[float]:
    """0, step, 2 step, ... < 360 (one direction round)."""
    n = int(round(360.0 / step_deg)) if step_deg > 0 else 0
    if n < 2 or abs(n * step_deg - 360.0) > 1e-6:
        raise ValueError(f"circular step must divide 360 degrees, got {step_deg}")
    return [i * step_deg for i in range(n)]


def zigzag(rig: Rig, step_deg: float = 60.0, elevation_deg: float = 0.0) -> list[View]:
    return _views(rig, "zigzag", [(az, elevation_deg) for az in zigzag_azimuths(step_deg)])


def circular(rig: Rig, step_deg: float = 60.0, elevation_deg: float = 0.0) -> list[View]:
    return _views(rig, "circular", [(az, elevation_deg) for az in circular_azimuths(step_deg)])


def random_views(rig: Rig, rng: np.random.Generator, count: int = 4,
                 elevation_range_deg: tuple[float, float] = (-30.0, 60.0)) -> list[View]:
    """Azimuth uniform in [-180, 180), elevation uniform in ``elevation_range_deg``."""
    lo, hi = elevation_range_deg
    if not (-90.0 < lo <= hi < 90.0):
        raise ValueError(f"elevation range must lie in (-90, 90), got {elevation_range_deg}")
    az = rng.uniform(-180.0, 180.0, size=count)
    el = rng.uniform(lo, hi, size=count)
    return _views(rig, "random", list(zip(az.tolist(), el.tolist())))


def table_views(rig: Rig, name: str, angles) -> list[View]:
    """The views of a named angle table, in its order: ``NAME_000``, ``NAME_001``, ..."""
    return _views(rig, name, [(float(az), float(el)) for az, el in angles])


def check_trajectories(names: list[str], tables: dict | None = None) -> None:
    """ValueError naming a trajectory that is neither built in nor a table, or a table that repeats a built-in."""
    tables = tables or {}
    for t in tables:
        if t in TRAJECTORIES:
            raise ValueError(f"view table {t!r}: the name of a built-in trajectory")
        if not t or not t.replace("_", "").replace("-", "").isalnum():
            raise ValueError(f"view table {t!r}: a name of letters, digits, '-' and '_'")
    for n in names:
        if n not in TRAJECTORIES and n not in tables:
            raise ValueError(f"unknown trajectory {n!r}; known: {', '.join([*TRAJECTORIES, *tables])} (a view table "
                             f"is given by the key view_tables)")


def build_views(names: list[str], rig: Rig, rng: np.random.Generator, step_deg: float = 60.0, random_count: int = 4,
                random_elevation_deg: tuple[float, float] = (-30.0, 60.0), tables: dict | None = None) -> list[View]:
    """All views of the named trajectories (built in, or tables of ``tables``), in order; view names are unique
    across trajectories."""
    check_trajectories(names, tables)
    out: list[View] = []
    for name in names:
        if name == "zigzag":
            out += zigzag(rig, step_deg)
        elif name == "circular":
            out += circular(rig, step_deg)
        elif name == "random":
            out += random_views(rig, rng, random_count, random_elevation_deg)
        else:
            out += table_views(rig, name, (tables or {})[name])
    return out


def count_views(names: list[str], step_deg: float = 60.0, random_count: int = 4, tables: dict | None = None) -> int:
    """How many views :func:`build_views` makes (for progress bars, without building cameras)."""
    sizes = {"zigzag": len(zigzag_azimuths(step_deg)), "random": random_count,
             **{k: len(v) for k, v in (tables or {}).items()}}
    return sum(len(circular_azimuths(step_deg)) if n == "circular" else sizes[n] for n in names)
