"""Camera trajectories: zigzag (GarmentCrafter's progressive order), circular, random and evaluation views.

Every trajectory is a list of :class:`gcdata.views.View` on a :class:`gcdata.views.Rig` (angles in degrees, see
:mod:`gcdata.camera` for the convention). Random views draw from a ``numpy.random.Generator`` passed in
explicitly, and the drawn angles are part of the views, so they are recorded with the cameras.
"""
from __future__ import annotations

import numpy as np

from .views import Rig, View

TRAJECTORIES = ("zigzag", "circular", "random", "eval12", "eval6")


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


EVAL12_ANGLES = [(i * 30.0, 0.0 if i % 2 == 0 else 20.0) for i in range(12)]
EVAL6_ANGLES = [(i * 60.0, 20.0) for i in range(6)]


def eval12(rig: Rig) -> list[View]:
    """12 evaluation views: azimuth every 30 degrees, elevation alternating 0 and 20 degrees."""
    return _views(rig, "eval12", EVAL12_ANGLES)


def eval6(rig: Rig) -> list[View]:
    """6 evaluation views at 20 degrees elevation, azimuth every 60 degrees."""
    return _views(rig, "eval6", EVAL6_ANGLES)


def build_views(names: list[str], rig: Rig, rng: np.random.Generator, step_deg: float = 60.0, random_count: int = 4,
                random_elevation_deg: tuple[float, float] = (-30.0, 60.0)) -> list[View]:
    """All views of the named trajectories, in order; view names are unique across trajectories."""
    out: list[View] = []
    for name in names:
        if name == "zigzag":
            out += zigzag(rig, step_deg)
        elif name == "circular":
            out += circular(rig, step_deg)
        elif name == "random":
            out += random_views(rig, rng, random_count, random_elevation_deg)
        elif name == "eval12":
            out += eval12(rig)
        elif name == "eval6":
            out += eval6(rig)
        else:
            raise ValueError(f"unknown trajectory {name!r}; known: {', '.join(TRAJECTORIES)}")
    return out


def count_views(names: list[str], step_deg: float = 60.0, random_count: int = 4) -> int:
    """How many views :func:`build_views` makes (for progress bars, without building cameras)."""
    sizes = {"zigzag": len(zigzag_azimuths(step_deg)), "random": random_count, "eval12": 12, "eval6": 6}
    return sum(len(circular_azimuths(step_deg)) if n == "circular" else sizes[n] for n in names)
