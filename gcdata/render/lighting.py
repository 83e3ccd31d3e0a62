"""Lighting of the ground-truth renders: environments fixed in the normalised world frame (Y up, front +Z), so a
surface point's diffuse shading is the same from every view and the simulator's warps stay consistent.

Presets (``lighting`` key of ``configs/render.yaml``):

* ``sky`` (default): a sky brighter from above than from below, plus a broad key lobe from the front right, above
  (azimuth 30 deg towards +X, elevation 50 deg). Folds and the garment's shape show in the shading; it is one
  latitude-longitude map, importance-sampled by Mitsuba's ``envmap`` emitter.
* ``uniform``: a constant white environment (shading is ambient occlusion only: untextured garments look flat).
* ``envmap``: an HDR environment map file the user supplies (``envmap`` key: EXR or HDR, latitude-longitude,
  +Y up), scaled by ``env_radiance`` and turned about +Y by ``envmap_rotation_deg``.

Brightness: the sky is scaled so that the brightest irradiance it gives any unoccluded surface equals that of the
uniform environment of radiance ``env_radiance`` (pi * env_radiance): a white surface facing the key renders white
and nothing clips; surfaces turned away are darker. ``random_lighting`` (augmentation, seeded per asset and
recorded in ``meta.json``) turns the key about +Y by up to +-90 deg, sets its elevation in [20, 70] deg and scales
the whole by [0.85, 1.15] (a user map: turned by [0, 360) deg and scaled the same).

The map's direction convention is Mitsuba's envmap (checked against the emitter in the tests): row r of H at polar
angle theta = pi r / (H - 1) from +Y (the first and last rows are the poles); column c of W at
phi = 2 pi (c + 0.5) / W, direction (sin theta sin phi, cos theta, -sin theta cos phi): +X at a quarter of the
width, +Z at the middle.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, cast, get_args

import numpy as np

from ..errors import ConfigError

LightingName = Literal["sky", "uniform", "envmap"]
LIGHTINGS: tuple[str, ...] = get_args(LightingName)
SKY_MAP_SIZE = (32, 64)  # (H, W) of the generated map: the sky is smooth; 5.6 deg pixels (a larger map: slower, same look)
KEY_AZIMUTH_DEG, KEY_ELEVATION_DEG = 30.0, 50.0
# Chosen by benchmarks/lighting_sweep.py (untextured shared outfits, 512 px): a cosine key lobe shows the shape about
# as well as narrower ones with less noise, since the renderer samples the sky by the surface's cosine; emitter
# sampling (MIS) lowers the noise a little at several times the cost per view, less than more samples would.
KEY_EXPONENT = 1.0      # the key lobe: max(0, d . k)^1, a broad, soft light from the key direction
KEY_WEIGHT = 1.5        # key lobe peak radiance relative to the zenith of the sky gradient
SKY_BOTTOM = 0.2        # radiance straight below relative to straight above


@dataclass(frozen=True)
class Lighting:
    """What lights one asset's renders (resolved from the config and, for random lighting, the asset's draw)."""
    kind: str = "sky"
    radiance: float = 1.0
    key_azimuth_deg: float = KEY_AZIMUTH_DEG
    key_elevation_deg: float = KEY_ELEVATION_DEG
    scale: float = 1.0
    envmap: str | None = None
    rotation_deg: float = 0.0

    @classmethod
    def from_record(cls, record: dict | None) -> "Lighting":
        """The lighting a render's ``meta.json`` recorded (renders made before lighting was recorded: uniform)."""
        if not record:
            return cls("uniform")
        return cls(record["kind"], float(record.get("radiance", 1.0)),
                   float(record.get("key_azimuth_deg", KEY_AZIMUTH_DEG)),
                   float(record.get("key_elevation_deg", KEY_ELEVATION_DEG)), float(record.get("scale", 1.0)),
                   record.get("file"), float(record.get("rotation_deg", 0.0)))

    def record(self) -> dict:
        """The lighting as written to ``meta.json``."""
        r = {"kind": self.kind, "radiance": self.radiance, "scale": self.scale,
             "frame": "normalised world (Y up, front +Z); fixed for every view of the asset"}
        if self.kind == "sky":
            r.update(key_azimuth_deg=self.key_azimuth_deg, key_elevation_deg=self.key_elevation_deg,
                     key_exponent=KEY_EXPONENT, key_weight=KEY_WEIGHT, sky_bottom=SKY_BOTTOM,
                     map_size=list(SKY_MAP_SIZE), normalisation="max irradiance = pi * radiance * scale")
        if self.kind == "envmap":
            p = Path(cast(str, self.envmap))  # an envmap lighting names its file
            r.update(file=str(p), sha256=hashlib.sha256(p.read_bytes()).hexdigest(), rotation_deg=self.rotation_deg)
        return r


def map_directions(h: int, w: int) -> np.ndarray:
    """Unit directions (H, W, 3) of a latitude-longitude map's pixel centres, in Mitsuba's envmap convention."""
    theta = np.pi * np.arange(h) / (h - 1)
    phi = 2.0 * np.pi * (np.arange(w) + 0.5) / w
    t, p = np.meshgrid(theta, phi, indexing="ij")
    return np.stack([np.sin(t) * np.sin(p), np.cos(t), -np.sin(t) * np.cos(p)], axis=-1)


def direction(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """World direction of an azimuth (from +Z towards +X) and elevation (towards +Y), as the cameras use them."""
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    return np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])


def _solid_angles(h: int, w: int) -> np.ndarray:
    """Solid angle each map sample stands for: its row's band of theta (half a row at the poles) over its column's
    share of 2 pi; they sum to 4 pi."""
    theta = np.pi * np.arange(h) / (h - 1)
    half = np.pi / (2 * (h - 1))
    lo, hi = np.clip(theta - half, 0, np.pi), np.clip(theta + half, 0, np.pi)
    return np.repeat(((np.cos(lo) - np.cos(hi)) * (2.0 * np.pi / w))[:, None], w, axis=1)


def max_irradiance(radiance: np.ndarray, samples: int = 1024) -> float:
    """Largest cosine-weighted integral of a map (H, W) over the hemispheres of ``samples`` normals (Fibonacci)."""
    h, w = radiance.shape
    d = map_directions(h, w).reshape(-1, 3)
    weight = (radiance * _solid_angles(h, w)).reshape(-1)
    i = np.arange(samples) + 0.5
    y = 1.0 - 2.0 * i / samples
    r = np.sqrt(1.0 - y * y)
    a = np.pi * (1.0 + 5.0 ** 0.5) * i
    normals = np.stack([r * np.cos(a), y, r * np.sin(a)], axis=1)
    return float(np.max(np.clip(normals @ d.T, 0.0, None) @ weight))


def sky_map(light: Lighting) -> np.ndarray:
    """The sky preset as a float32 (H, W, 3) radiance map (grey), normalised as the module docstring says."""
    h, w = SKY_MAP_SIZE
    d = map_directions(h, w)
    sky = SKY_BOTTOM + (1.0 - SKY_BOTTOM) * 0.5 * (d[..., 1] + 1.0)
    key = direction(light.key_azimuth_deg, light.key_elevation_deg)
    lobe = np.clip(d @ key, 0.0, None) ** KEY_EXPONENT
    radiance = sky + KEY_WEIGHT * lobe
    radiance *= np.pi * light.radiance * light.scale / max_irradiance(radiance)
    return np.repeat(radiance[..., None], 3, axis=-1).astype(np.float32)


def draw_lighting(kind: str, radiance: float, envmap: str | None, rotation_deg: float,
                  rng: np.random.Generator | None) -> Lighting:
    """The lighting of one asset: the preset, or (``rng`` given: random lighting) the preset with a seeded draw."""
    if rng is None:
        return Lighting(kind, radiance, envmap=envmap, rotation_deg=rotation_deg)
    az, el, scale, turn = rng.uniform(-90.0, 90.0), rng.uniform(20.0, 70.0), rng.uniform(0.85, 1.15), \
        rng.uniform(0.0, 360.0)
    if kind == "sky":
        return Lighting(kind, radiance, KEY_AZIMUTH_DEG + az, el, scale)
    if kind == "envmap":
        return Lighting(kind, radiance, scale=scale, envmap=envmap, rotation_deg=(rotation_deg + turn) % 360.0)
    return Lighting(kind, radiance, scale=scale)


def check_envmap(path: str | None, key: str = "envmap") -> None:
    """ConfigError naming the key and file unless ``path`` is a readable EXR/HDR file."""
    if not path:
        raise ConfigError(f"key '{key}': lighting 'envmap' needs an EXR or HDR file")
    p = Path(path)
    if p.suffix.lower() not in (".exr", ".hdr"):
        raise ConfigError(f"key '{key}': {p}: an environment map must be .exr or .hdr")
    if not p.is_file():
        raise ConfigError(f"key '{key}': {p}: file not found")


def emitter(light: Lighting) -> dict:
    """The Mitsuba emitter dict of a lighting (requires a Mitsuba variant to be set)."""
    import mitsuba as mi

    if light.kind == "uniform":
        return {"type": "constant", "radiance": {"type": "rgb", "value": float(light.radiance * light.scale)}}
    if light.kind == "sky":
        return {"type": "envmap", "bitmap": mi.Bitmap(sky_map(light))}
    try:
        bitmap = mi.Bitmap(str(light.envmap))
    except Exception as e:  # Mitsuba raises RuntimeError with its own message for unreadable images
        raise ConfigError(f"key 'envmap': {light.envmap}: not a readable environment map ({e})") from None
    return {"type": "envmap", "bitmap": bitmap, "scale": float(light.radiance * light.scale),
            "to_world": mi.ScalarTransform4f().rotate([0, 1, 0], float(light.rotation_deg))}
