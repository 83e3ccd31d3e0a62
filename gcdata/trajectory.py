"""Camera trajectories: zigzag (GarmentCrafter's progressive order), circular, random and evaluation views.

Every trajectory is a list of :class:`ViewSpec` (name, azimuth, elevation, in degrees; see :mod:`gcdata.camera` for
the angle convention). Random views draw from a ``numpy.random.Generator`` passed in explicitly, and the drawn angles
are part of the returned specs, so they are recorded with the cameras.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .camera import Camera, Intrinsics, orbit_camera

TRAJECTORIES = ("zigzag", "circular", "random", "eval12", "eval6")


@dataclass(frozen=True)
class ViewSpec:
    name: str
    trajectory: str
    index: int
    azimuth_deg: float
    elevation_deg: float

    def camera(self, intrinsics: Intrinsics, distance: float) -> Camera:
        return orbit_camera(intrinsics, self.azimuth_deg, self.elevation_deg, distance)

    def to_dict(self) -> dict:
        return asdict(self)


def _specs(trajectory: str, angles: list[tuple[float, float]]) -> list[ViewSpec]:
    return [ViewSpec(f"{trajectory}_{i:03d}", trajectory, i, float(az), float(el)) for i, (az, el) in enumerate(angles)]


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


def zigzag(step_deg: float = 60.0, elevation_deg: float = 0.0) -> list[ViewSpec]:
    return _specs("zigzag", [(az, elevation_deg) for az in zigzag_azimuths(step_deg)])


def circular(step_deg: float = 60.0, elevation_deg: float = 0.0) -> list[ViewSpec]:
    """0, step, 2 step, ... < 360 (one direction round)."""
    n = int(round(360.0 / step_deg))
    if n < 2 or abs(n * step_deg - 360.0) > 1e-6:
        raise ValueError(f"circular step must divide 360 degrees, got {step_deg}")
    return _specs("circular", [(i * step_deg, elevation_deg) for i in range(n)])


def random_views(rng: np.random.Generator, count: int = 4, elevation_range_deg: tuple[float, float] = (-30.0, 60.0)) -> list[ViewSpec]:
    """Azimuth uniform in [-180, 180), elevation uniform in ``elevation_range_deg``."""
    lo, hi = elevation_range_deg
    if not (-90.0 < lo <= hi < 90.0):
        raise ValueError(f"elevation range must lie in (-90, 90), got {elevation_range_deg}")
    az = rng.uniform(-180.0, 180.0, size=count)
    el = rng.uniform(lo, hi, size=count)
    return _specs("random", list(zip(az.tolist(), el.tolist())))


def eval12() -> list[ViewSpec]:
    """12 evaluation views: azimuth every 30 degrees, elevation alternating 0 and 20 degrees."""
    return _specs("eval12", [(i * 30.0, 0.0 if i % 2 == 0 else 20.0) for i in range(12)])


def eval6() -> list[ViewSpec]:
    """6 evaluation views at 20 degrees elevation, azimuth every 60 degrees."""
    return _specs("eval6", [(i * 60.0, 20.0) for i in range(6)])


def build_views(names: list[str], rng: np.random.Generator, step_deg: float = 60.0, random_count: int = 4,
                random_elevation_deg: tuple[float, float] = (-30.0, 60.0)) -> list[ViewSpec]:
    """All views of the named trajectories, in order; view names are unique across trajectories."""
    out: list[ViewSpec] = []
    for name in names:
        if name == "zigzag":
            out += zigzag(step_deg)
        elif name == "circular":
            out += circular(step_deg)
        elif name == "random":
            out += random_views(rng, random_count, random_elevation_deg)
        elif name == "eval12":
            out += eval12()
        elif name == "eval6":
            out += eval6()
        else:
            raise ValueError(f"unknown trajectory {name!r}; known: {', '.join(TRAJECTORIES)}")
    return out
