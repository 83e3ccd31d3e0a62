"""``ours``: the GarmentCrafter reference pipeline on the progressive engine, with pluggable completers.

From the input view I_0: the depth estimator gives D_0 and the cloud P_0; along the zigzag (or circular) trajectory
each step warps the cloud into the next view, completes image and depth (:mod:`gceval.completers`), aligns and
merges the new pixels with the engine's error-reduction measures (:mod:`gcdata.progressive`); random views then
fill what the trajectory missed. The final cloud is meshed by Screened Poisson (:mod:`gceval.meshing`). Novel views
are synthesized the same way: the final cloud warped into the camera, completed by the image completer.

``oracle`` is the same pipeline with the ground truth as every completer: the pipeline's upper bound.
"""
from __future__ import annotations

import time
from typing import ClassVar
from pathlib import Path

import numpy as np

from gcdata.camera import Camera, relative_pose
from gcdata.progressive import ProgressiveEngine, StepInput, splat
from gcdata.trajectory import circular, random_views, zigzag
from gcdata.views import Rig, View

from ..completers import DEPTH_COMPLETERS, DEPTH_ESTIMATORS, IMAGE_COMPLETERS, Anchor, CompletionPipeline
from ..config import MeshingOptions, MethodOptions, OursOptions, ShapePriorOptions
from ..meshing import mesh_point_cloud, meshing_settings
from . import Method, MethodInput, Reconstruction


class Ours(Method):
    """GarmentCrafter's progressive pipeline: zigzag completion and merging, random views, Screened Poisson."""

    synthesizes = True
    family: str | None = None  # forces a completer family (the oracle)
    option_sections: ClassVar[tuple[type, ...]] = (OursOptions, ShapePriorOptions, MeshingOptions)

    def __init__(self, options: MethodOptions | None = None):
        super().__init__(options or MethodOptions())
        o = self.options
        family = self.family or o.completer
        self.specs = {"depth_estimator": o.depth_estimator or family, "image_completer": o.image_completer or family,
                      "depth_completer": o.depth_completer or family}
        self.estimator = DEPTH_ESTIMATORS.build(self.specs["depth_estimator"], o)
        self.image = IMAGE_COMPLETERS.build(self.specs["image_completer"], o)
        self.depth = DEPTH_COMPLETERS.build(self.specs["depth_completer"], o)
        self.uses_ground_truth = any(getattr(p, "uses_ground_truth", False)
                                     for p in (self.estimator, self.image, self.depth))
        # the cloud is exact where every completer is the ground truth's: it is meshed finely (gceval.meshing)
        self.cloud = "fine" if set(self.specs.values()) == {"oracle"} else "completed"
        self._state: dict[str, tuple] = {}

    @classmethod
    def variant_name(cls, o, d) -> list[str]:
        parts = []
        if o.completer != d.completer:
            parts.append(o.completer)
        if o.learned_weights:
            parts.append(f"weights-{Path(o.learned_weights).name}")
        for k in ("image_completer", "depth_completer", "depth_estimator"):
            v = getattr(o, k)
            if v:
                parts.append(f"{k.split('_')[0]}-{v.rpartition(':')[2]}")
        if o.trajectory != d.trajectory:
            parts.append(o.trajectory)
        if o.step_deg != d.step_deg:
            parts.append(f"step{o.step_deg:g}")
        return parts

    def describe(self) -> dict:
        o = self.options
        return {"completers": self.specs, "trajectory": o.trajectory, "step_deg": o.step_deg,
                "random_views": o.random_views,
                "poisson": {"depth": meshing_settings(o, self.cloud)["depth"], "iters": o.poisson_iters,
                            "trim_distance": o.trim_distance, "density_trim": o.density_trim,
                            "min_component_fraction": o.min_component_fraction,
                            "color_subdivisions": meshing_settings(o, self.cloud)["color_subdivisions"]}}

    def _views(self, inp: MethodInput) -> list[View]:
        o = self.options
        rig = Rig(inp.camera.intrinsics, float(np.linalg.norm(inp.camera.center)))
        traj = zigzag(rig, o.step_deg) if o.trajectory == "zigzag" else circular(rig, o.step_deg)
        rand = random_views(rig, np.random.default_rng(inp.seed), o.random_views, tuple(o.random_elevation_deg))
        return traj[1:] + rand

    def reconstruct(self, inp: MethodInput) -> Reconstruction:
        t0 = time.perf_counter()
        o = self.options
        anchor = Anchor(inp.image, inp.camera, inp.seed, ground_truth=inp.ground_truth)
        depth, mask = self.estimator.estimate(anchor)
        depth = np.asarray(depth, np.float32)
        mask = np.asarray(mask, bool) & (inp.image[..., 3] > 0.5) & np.isfinite(depth) & (depth > 0)
        anchor.depth, anchor.mask = np.where(mask, depth, 0.0).astype(np.float32), mask
        pipeline = CompletionPipeline(self.image, self.depth)
        pipeline.begin(anchor)
        engine = ProgressiveEngine(pipeline, o.progressive)
        start = View("input", "input", 0, 0.0, 0.0, inp.camera)
        steps = []
        for rec in engine.run(start, anchor.rgb, anchor.depth, mask, self._views(inp)):
            steps.append({"step": rec.index, "view": rec.view.name, "known_pixels": int(rec.warped.mask.sum()),
                          "merged_pixels": int(rec.merged_mask.sum()), "carved_pixels": rec.carved_px,
                          "points_after": rec.points_after})
        t1 = time.perf_counter()
        cloud = engine.cloud
        if len(cloud) == 0:
            raise ValueError("the progressive loop produced no points (empty input mask?)")
        mesh = mesh_point_cloud(cloud.xyz, cloud.normal, cloud.rgb, o, self.cloud)
        self._state = {inp.asset_id: (engine, pipeline, anchor)}
        return Reconstruction(cloud.xyz.astype(np.float64), cloud.rgb.astype(np.float64),
                              cloud.normal.astype(np.float64), mesh,
                              info={"steps": steps, "points": len(cloud), "loop_s": round(t1 - t0, 3),
                                    "meshing_s": round(time.perf_counter() - t1, 3), **self.describe()})

    def synthesize(self, inp: MethodInput, cameras: list[Camera]) -> list[np.ndarray]:
        if inp.asset_id not in self._state:
            self.reconstruct(inp)
        engine, pipeline, anchor = self._state[inp.asset_id]
        c = engine.cloud
        out = []
        for i, cam in enumerate(cameras):
            warped = splat(c.xyz, c.rgb, c.normal, c.radius, cam, self.options.progressive.splat_settings())
            R, T = relative_pose(inp.camera, cam)
            step = StepInput(i, View(f"nvs_{i:03d}", "nvs", i, 0.0, 0.0, cam), warped, anchor.rgb, R, T)
            done = pipeline.complete(step)
            out.append(np.concatenate([done.rgb, done.mask[..., None].astype(np.float32)], axis=-1))
        return out


class Oracle(Ours):
    """`ours` with ground-truth completers: the pipeline's upper bound (it sees the ground truth)."""

    family = "oracle"
    uses_ground_truth = True
    option_sections = (OursOptions, MeshingOptions)

    @classmethod
    def variant_name(cls, o, d) -> list[str]:
        return []  # the oracle's completers are fixed; its run is "oracle" whatever the options
