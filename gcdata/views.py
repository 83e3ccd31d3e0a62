"""The one view record: where a view's camera is, how it was planned, and which files hold its render.

A :class:`View` is made once by the trajectory planner (:mod:`gcdata.trajectory`), given its render seed and files
by the renderer, written to ``cameras.json`` by :meth:`View.to_dict`, and read back by every later stage
(simulate, evaluate) with :meth:`View.from_dict` exactly as written -- nobody recomputes a view from its angles.
Angles are degrees (see :mod:`gcdata.camera` for the orbit convention); files are relative to the asset folder.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

from .camera import Camera, Intrinsics, orbit_camera
from .errors import LayoutError


@dataclass(frozen=True)
class Rig:
    """Cameras on a sphere around the origin: shared intrinsics, distance in normalised units."""

    intrinsics: Intrinsics
    distance: float

    def camera(self, azimuth_deg: float, elevation_deg: float) -> Camera:
        return orbit_camera(self.intrinsics, azimuth_deg, elevation_deg, self.distance)


class ViewFiles(Mapping):
    """Paths of one view's rendered files, relative to the asset folder, keyed by the layer's file key (``rgb``,
    ``depth``, ``mask``, ``normal``, ``parts``, ``albedo``, ``rgb_linear``: :data:`gcdata.layout.render.LAYERS`).
    A view holds the layers it was rendered with; ``files.rgb`` is ``files.get('rgb')`` (None when absent)."""

    def __init__(self, paths: Mapping[str, str] | None = None, **more: str):
        self._paths = {k: str(v) for k, v in {**(paths or {}), **more}.items() if v is not None}

    def __getitem__(self, key: str) -> str:
        return self._paths[key]

    def __iter__(self):
        return iter(self._paths)

    def __len__(self) -> int:
        return len(self._paths)

    def __getattr__(self, key: str):
        if key.startswith("_"):
            raise AttributeError(key)
        return self._paths.get(key)

    def __eq__(self, other) -> bool:
        return isinstance(other, ViewFiles) and self._paths == other._paths

    def __hash__(self) -> int:
        return hash(tuple(sorted(self._paths.items())))

    def __repr__(self) -> str:
        return f"ViewFiles({self._paths!r})"

    def to_dict(self) -> dict:
        return dict(self._paths)


@dataclass(frozen=True, eq=False)
class View:
    name: str  # unique within an asset: TRAJECTORY_NNN
    trajectory: str  # zigzag, circular, random, or the name of an angle table (a protocol's eval12, eval6)
    index: int  # position along its trajectory
    azimuth_deg: float
    elevation_deg: float
    camera: Camera
    seed: int | None = None  # render noise seed (set by the renderer)
    files: ViewFiles | None = None  # set by the renderer

    def rendered(self, seed: int, files: ViewFiles) -> "View":
        return replace(self, seed=int(seed), files=files)

    def to_dict(self) -> dict:
        """The ``cameras.json`` entry of this view."""
        d = {"name": self.name, "trajectory": self.trajectory, "index": self.index, "azimuth_deg": self.azimuth_deg,
             "elevation_deg": self.elevation_deg, "seed": self.seed}
        d.update(self.camera.to_dict())
        if self.files is not None:
            d["files"] = self.files.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict, where: str = "cameras.json") -> "View":
        """Read a ``cameras.json`` entry back; LayoutError naming ``where`` if it is inconsistent."""
        try:
            files = ViewFiles(dict(d["files"])) if d.get("files") is not None else None
            return cls(str(d["name"]), str(d["trajectory"]), int(d["index"]), float(d["azimuth_deg"]),
                       float(d["elevation_deg"]), Camera.from_dict(d), None if d.get("seed") is None else int(d["seed"]),
                       files)
        except (KeyError, TypeError, ValueError) as e:
            raise LayoutError(f"{where}: view {d.get('name', '?') if isinstance(d, dict) else '?'!s} is inconsistent "
                              f"({type(e).__name__}: {e})") from None
