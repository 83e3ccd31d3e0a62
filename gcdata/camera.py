"""The one camera model of the toolkit: pinhole intrinsics, OpenCV extrinsics, projection.

Conventions (see docs/conventions.md):

* World frame: the normalised asset frame, right-handed, **+Y up**, garment front towards **+Z**, units where the
  asset's largest bounding-box extent is 1 (by default).
* Camera axes: **OpenCV** -- x right, y down, z forward (into the scene). ``c2w`` maps camera to world, ``w2c`` is its
  inverse. nerfstudio / NeRF ``transform_matrix`` uses OpenGL axes (x right, y up, z backward); use
  :func:`opencv_to_opengl` for that.
* Pixels: (u, v) with u to the right, v down; the top-left *corner* of the image is (0, 0), so the centre of pixel
  (col, row) is (col + 0.5, row + 0.5). ``cx = w / 2`` and ``cy = h / 2`` put the principal point at the image centre.
* Depth: **z-depth** (planar, distance along the camera's +z axis), never ray distance, unless a name says ``ray``.
* Azimuth/elevation: camera position ``distance * (cos(el) sin(az), sin(el), cos(el) cos(az))``; azimuth 0 looks at
  the garment front from +Z, positive azimuth moves the camera towards +X, positive elevation looks down from above.

Renderer, simulator, pipeline and metrics all use this module, so their geometry agrees by construction.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

OPENCV_TO_OPENGL = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels (OpenCV K). ``width``/``height`` in pixels."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self):
        for name in ("fx", "fy"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v) and v > 0):
                raise ValueError(f"intrinsics {name} must be a positive finite number of pixels, got {v!r}")
        for name in ("cx", "cy"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v)):
                raise ValueError(f"intrinsics {name} must be a finite number of pixels, got {v!r}")
        for name in ("width", "height"):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and v > 0):
                raise ValueError(f"intrinsics {name} must be a positive whole number of pixels, got {v!r}")

    @classmethod
    def from_fov(cls, fov_x_deg: float, width: int, height: int | None = None) -> "Intrinsics":
        """Square pixels, principal point at the image centre, horizontal field of view ``fov_x_deg`` (degrees)."""
        height = width if height is None else height
        if not (0.0 < fov_x_deg < 180.0):
            raise ValueError(f"field of view must be in (0, 180) degrees, got {fov_x_deg}")
        if width <= 0 or height <= 0:
            raise ValueError(f"resolution must be positive, got {width}x{height}")
        f = 0.5 * width / np.tan(np.deg2rad(fov_x_deg) / 2.0)
        return cls(float(f), float(f), width / 2.0, height / 2.0, int(width), int(height))

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def fov_x_deg(self) -> float:
        return float(np.rad2deg(2.0 * np.arctan(0.5 * self.width / self.fx)))

    def scaled(self, width: int, height: int | None = None) -> "Intrinsics":
        """The same camera at another resolution (field of view kept)."""
        height = round(self.height * width / self.width) if height is None else height
        sx, sy = width / self.width, height / self.height
        return Intrinsics(self.fx * sx, self.fy * sy, self.cx * sx, self.cy * sy, int(width), int(height))

    def to_dict(self) -> dict:
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy, "width": self.width, "height": self.height}

    @classmethod
    def from_dict(cls, d: dict) -> "Intrinsics":
        return cls(float(d["fx"]), float(d["fy"]), float(d["cx"]), float(d["cy"]), int(d["width"]), int(d["height"]))


@dataclass(frozen=True)
class Camera:
    """A posed pinhole camera: intrinsics plus camera-to-world (OpenCV axes, 4x4)."""

    intrinsics: Intrinsics
    c2w: np.ndarray

    def __post_init__(self):
        c2w = np.asarray(self.c2w, dtype=np.float64)
        if c2w.shape != (4, 4) or not np.all(np.isfinite(c2w)):
            raise ValueError(f"c2w must be a finite 4x4 matrix, got shape {c2w.shape}" if c2w.shape != (4, 4)
                             else "c2w must be a finite 4x4 matrix (it holds NaN or infinite values)")
        check_rigid(c2w, "c2w")
        object.__setattr__(self, "c2w", c2w)

    @property
    def w2c(self) -> np.ndarray:
        return invert_rigid(self.c2w)

    @property
    def center(self) -> np.ndarray:
        """Camera centre in world coordinates."""
        return self.c2w[:3, 3].copy()

    @property
    def forward(self) -> np.ndarray:
        """Unit viewing direction (camera +z) in world coordinates."""
        return self.c2w[:3, 2].copy()

    @property
    def width(self) -> int:
        return self.intrinsics.width

    @property
    def height(self) -> int:
        return self.intrinsics.height

    # -- projection ---------------------------------------------------------------------------------------------
    def world_to_camera(self, points: np.ndarray) -> np.ndarray:
        return transform_points(self.w2c, points)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points (N,3) -> pixel coordinates (N,2) (continuous, corner convention) and z-depth (N,)."""
        pc = self.world_to_camera(np.asarray(points, dtype=np.float64))
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.intrinsics.fx * pc[:, 0] / z + self.intrinsics.cx
            v = self.intrinsics.fy * pc[:, 1] / z + self.intrinsics.cy
        return np.stack([u, v], axis=1), z

    def pixel_centers(self) -> np.ndarray:
        """(H, W, 2) continuous pixel coordinates of every pixel centre."""
        cols = np.arange(self.width) + 0.5
        rows = np.arange(self.height) + 0.5
        uu, vv = np.meshgrid(cols, rows)
        return np.stack([uu, vv], axis=-1)

    def camera_directions(self, pixels: np.ndarray) -> np.ndarray:
        """Pixel coordinates (...,2) -> camera-space directions (...,3) with z = 1 (so depth * dir is the point)."""
        k = self.intrinsics
        x = (pixels[..., 0] - k.cx) / k.fx
        y = (pixels[..., 1] - k.cy) / k.fy
        return np.stack([x, y, np.ones_like(x)], axis=-1)

    def unproject(self, pixels: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Pixel coordinates (...,2) and z-depth (...) -> world points (...,3)."""
        pc = self.camera_directions(pixels) * np.asarray(depth)[..., None]
        return transform_points(self.c2w, pc)

    def unproject_depth_map(self, depth: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every masked pixel of a z-depth map -> (world points (N,3), pixel indices (N,2) as (row, col))."""
        if depth.shape != (self.height, self.width):
            raise ValueError(f"depth map is {depth.shape}, camera is {self.height}x{self.width}")
        rows, cols = np.nonzero(mask)
        pix = np.stack([cols + 0.5, rows + 0.5], axis=1)
        return self.unproject(pix, depth[rows, cols]), np.stack([rows, cols], axis=1)

    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        """One primary ray through every pixel centre: origins (H*W,3), unit directions (H*W,3), row-major."""
        d_cam = self.camera_directions(self.pixel_centers()).reshape(-1, 3)
        d = transform_points(self.c2w[:3, :3], d_cam)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        o = np.broadcast_to(self.center, d.shape).copy()
        return o, d

    # -- serialisation ------------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "intrinsics": self.intrinsics.to_dict(),
            "K": self.intrinsics.K.tolist(),
            "c2w_opencv": self.c2w.tolist(),
            "w2c_opencv": self.w2c.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Camera":
        cam = cls(Intrinsics.from_dict(d["intrinsics"]), np.array(d["c2w_opencv"], dtype=np.float64))
        if "w2c_opencv" in d and not np.allclose(cam.w2c, np.array(d["w2c_opencv"]), atol=1e-6):
            raise ValueError("c2w_opencv and w2c_opencv are not inverse to each other")
        return cam


def transform_points(m: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply the affine part of a 4x4 (or a 3x3 linear map) to points (...,3).

    Written out per coordinate instead of ``points @ R.T``: a (N,3)x(3,3) product gains nothing from BLAS, and
    OpenBLAS threads stall badly on such skinny products when the machine is busy."""
    m = np.asarray(m)
    p = np.asarray(points)
    r = m[:3, :3]
    out = np.empty(p.shape, dtype=np.result_type(p.dtype, np.float32))
    for i in range(3):
        out[..., i] = p[..., 0] * r[i, 0] + p[..., 1] * r[i, 1] + p[..., 2] * r[i, 2]
        if m.shape[0] == 4:
            out[..., i] += m[i, 3]
    return out


RIGID_TOLERANCE = 1e-6  # |R^T R - I| and |det R - 1|: float64 poses written as JSON round-trip far closer


def check_rigid(m: np.ndarray, name: str = "matrix") -> None:
    """ValueError unless the 4x4 ``m`` is a rigid transform: a rotation (orthonormal, determinant +1: no scale,
    shear or mirror) and a translation, bottom row (0, 0, 0, 1). Every camera is one (see :func:`invert_rigid`)."""
    r = m[:3, :3]
    if not np.allclose(m[3], (0.0, 0.0, 0.0, 1.0), rtol=0.0, atol=RIGID_TOLERANCE):
        raise ValueError(f"{name} is not a rigid transform: bottom row {np.round(m[3], 6).tolist()}, not [0, 0, 0, 1]")
    det = float(np.linalg.det(r))
    if abs(det) < 1e-9:
        raise ValueError(f"{name} is singular (its rotation block has determinant {det:.3g})")
    err = float(np.abs(r.T @ r - np.eye(3)).max())
    if err > RIGID_TOLERANCE or abs(det - 1.0) > RIGID_TOLERANCE:
        raise ValueError(f"{name} is not a rigid transform: its 3x3 block is not a rotation (|R^T R - I| = {err:.3g}, "
                         f"det = {det:.6g}; scale, shear or a mirror)")


def invert_rigid(m: np.ndarray) -> np.ndarray:
    """Inverse of a 4x4 rigid transform (rotation + translation)."""
    r, t = m[:3, :3], m[:3, 3]
    out = np.eye(4)
    out[:3, :3] = r.T
    out[:3, 3] = -r.T @ t
    return out


def opencv_to_opengl(c2w: np.ndarray) -> np.ndarray:
    """Camera-to-world with OpenCV axes -> camera-to-world with OpenGL/NeRF axes (y up, z backward)."""
    return np.asarray(c2w) @ OPENCV_TO_OPENGL


def look_at(eye: np.ndarray, target: np.ndarray = np.zeros(3), up: np.ndarray = np.array([0.0, 1.0, 0.0])) -> np.ndarray:
    """OpenCV camera-to-world for a camera at ``eye`` looking at ``target``; image 'up' is as close to ``up`` as
    possible (y down in the image is -up)."""
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    x = np.cross(-np.asarray(up, dtype=np.float64), z)  # OpenCV: x = y cross z, with y = -up
    n = np.linalg.norm(x)
    if n < 1e-9:  # looking straight along up: pick any perpendicular
        x = np.cross(np.array([0.0, 0.0, 1.0]), z)
        n = np.linalg.norm(x)
    x /= n
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, eye
    return m


def orbit_position(azimuth_deg: float, elevation_deg: float, distance: float) -> np.ndarray:
    """Camera centre on a sphere around the origin (see module docstring for the angle convention)."""
    az, el = np.deg2rad(azimuth_deg), np.deg2rad(elevation_deg)
    return distance * np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])


def orbit_camera(intrinsics: Intrinsics, azimuth_deg: float, elevation_deg: float, distance: float) -> Camera:
    return Camera(intrinsics, look_at(orbit_position(azimuth_deg, elevation_deg, distance)))


def relative_pose(src: Camera, dst: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Rotation R (3x3) and translation T (3) from camera ``src`` to camera ``dst`` (OpenCV axes):
    a point with src-camera coordinates x maps to dst-camera coordinates ``R @ x + T``."""
    m = dst.w2c @ src.c2w
    return m[:3, :3].copy(), m[:3, 3].copy()
