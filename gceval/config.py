"""Keys of ``configs/eval.yaml``: the evaluation run, the protocol it scores under, and the options methods take.

Every ``gceval run`` flag sets one of these keys (flags are derived from the dataclasses, as for ``gcdata``).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from gcdata.config import key, load_config, to_dict
from gcdata.engine import EngineOptions
from gcdata.progressive import ProgressiveConfig

CONFIGS = Path(__file__).resolve().parent / "configs"
PROTOCOL_NAME = "garmentcrafter-v1"


@dataclass
class ProtocolConfig:
    """The conditions of the benchmark (GarmentCrafter's Table 1 and NVS table), recorded in every summary."""

    resolution: int = key(512, help="ground-truth and scored image size, pixels")
    spp: int = key(24, help="samples per pixel of the ground truth (multijitter at 24: two seeds agree to >= 43 dB "
                            "PSNR on the shared assets; independent at 64, the earlier choice, to >= 41.6 at 1.8x the "
                            "time)")
    sampler: str = key("multijitter", help="sample generator of the ground truth (gcdata render's --sampler)")
    fov_deg: float = key(40.0, help="horizontal field of view of every view, degrees")
    camera_distance: float = key(2.0, help="camera distance from the origin, normalised units")
    background: str = key("white", help="colour every image is composited over before the image metrics: white or "
                                        "black")
    albedo_samples: int = key(4, help="rays per pixel axis when rendering a reconstruction (unlit, box filter)")
    chamfer_samples: int = key(100_000, help="surface samples of the Chamfer distance")
    fscore_threshold: float = key(0.01, help="F-score distance threshold, normalised units")

    def validate(self) -> None:
        if self.background not in ("white", "black"):
            raise ValueError(f"key 'protocol.background': must be 'white' or 'black', got {self.background!r}")
        from gcdata.render.scene import SAMPLERS

        if self.sampler not in SAMPLERS:
            raise ValueError(f"key 'protocol.sampler': must be one of {', '.join(SAMPLERS)}, got {self.sampler!r}")
        if not (16 <= self.resolution <= 4096) or self.spp < 1 or self.albedo_samples < 1:
            raise ValueError("keys 'protocol.resolution' (16..4096), 'protocol.spp', 'protocol.albedo_samples' (>= 1)")

    def render_settings(self) -> dict:
        """The `gcdata render` keys of the protocol's ground truth (everything else at the render defaults). Its
        lighting is the uniform white environment, whatever the training renders use: the protocol's figures were
        measured under it, and it does not favour a method that bakes one lighting into its colours."""
        return {"resolution": self.resolution, "spp": self.spp, "sampler": self.sampler, "fov_deg": self.fov_deg,
                "camera_distance": self.camera_distance, "trajectories": ["eval12", "eval6"], "random_views": 0,
                "max_rotation_deg": 0.0, "lighting": "uniform", "random_lighting": False}


@dataclass
class MethodOptions:
    """Options the built-in methods take (a plug-in method gets them too and uses what it wants)."""

    completer: str = key("classical", help="completer family of `ours`: classical, learned or oracle (sets the three "
                                           "below)")
    image_completer: str | None = key(None, help="image completer f_img: a name or module:Class (default: the "
                                                 "family's)")
    depth_completer: str | None = key(None, help="depth completer f_depth: a name or module:Class")
    depth_estimator: str | None = key(None, help="initial depth estimator I0 -> D0: a name or module:Class")
    learned_weights: str | None = key(None, help="learned completers: folder holding f_img.onnx and f_depth.onnx "
                                                 "(default: the weights shipped with gceval)")
    trajectory: str = key("zigzag", help="`ours`: zigzag or circular")
    step_deg: float = key(60.0, help="`ours`: trajectory step, degrees (30, 60, 90, 120)")
    random_views: int = key(4, help="`ours`: random views completed after the trajectory")
    random_elevation_deg: tuple[float, float] = key((-30.0, 60.0), help="`ours`: elevation range of random views")
    proxy_thickness: float = key(0.8, help="classical shape prior: depth of the inflated silhouette relative to a "
                                           "round cross-section")
    proxy_stride: int = key(2, help="classical shape prior: pixels between proxy vertices")
    poisson_depth: int = key(9, help="Screened Poisson octree depth")
    poisson_iters: int = key(8, help="Screened Poisson solver iterations per level")
    trim_distance: float = key(3.0, help="Poisson vertices farther than this many median point spacings from every "
                                         "point are removed (0: off)")
    density_trim: float = key(0.0, help="fraction of Poisson vertices with the lowest Poisson density also removed")
    min_component_fraction: float = key(0.02, help="connected components with fewer faces than this fraction of "
                                                   "the largest are removed")
    pred: str | None = key(None, help="`precomputed`: folder of another system's outputs (PRED/ASSET/...)")
    progressive: ProgressiveConfig = key(help="`ours`: the progressive engine's measures", factory=ProgressiveConfig)

    def validate(self) -> None:
        if self.trajectory not in ("zigzag", "circular"):
            raise ValueError(f"key 'options.trajectory': must be zigzag or circular, got {self.trajectory!r}")
        if not (0 < self.step_deg <= 180):
            raise ValueError(f"key 'options.step_deg': must be in (0, 180], got {self.step_deg}")
        if not (0.0 <= self.density_trim < 1.0):
            raise ValueError(f"key 'options.density_trim': must be in [0, 1), got {self.density_trim}")


@dataclass
class EvalConfig(EngineOptions):
    """Keys of ``configs/eval.yaml`` (every `gceval run` flag sets one of them)."""

    DEFAULTS: ClassVar[Path] = CONFIGS / "eval.yaml"

    method: str = key("ours", help="method name (`gceval methods` lists them) or module:Class")
    name: str | None = key(None, help="results folder name under OUT (default: from the method and its options)")
    assets: str | None = key(None, help="folder of garment files; default: the embedded sample garments")
    data: str | None = key(None, help="a protocol render made earlier (instead of --assets)")
    split: str = key("auto", help="assets evaluated: auto = the test split of the --data/--assets folder's "
                                  "splits.json when it has one, else all; a splits.json path (its test split); none")
    out: str = key("results", help="results folder")
    force: bool = key(False, help="re-evaluate assets whose results are complete")
    seed: int = key(0, help="seeds the methods' random choices and the metric samples")
    method_timeout_s: float = key(1800.0, help="a method call running longer fails its asset, seconds")
    options: MethodOptions = key(help="options of the methods", factory=MethodOptions)
    protocol: ProtocolConfig = key(help="the protocol's conditions", factory=ProtocolConfig)

    def validate(self) -> None:
        self.validate_engine()
        if self.assets and self.data:
            raise ValueError("keys 'assets' and 'data': give one or the other")
        if self.method_timeout_s <= 0:
            raise ValueError(f"key 'method_timeout_s': must be positive, got {self.method_timeout_s}")

    def run_name(self) -> str:
        """The results folder name: ``name`` or the method plus the options that make it a variant."""
        if self.name:
            return self.name
        base = self.method.rpartition(":")[2] if ":" in self.method else self.method
        o, d = self.options, MethodOptions()
        parts = [base]
        if base == "ours":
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
        if base == "precomputed" and o.pred:
            parts.append(Path(o.pred).name)
        return "-".join(parts)

    def method_settings(self) -> dict:
        """What the results of a run depend on, beyond the assets (for resume checks and the summary)."""
        return {"method": self.method, "options": to_dict(self.options), "protocol": to_dict(self.protocol),
                "seed": self.seed}


def load_eval_config(path=None, overrides: dict | None = None) -> EvalConfig:
    return load_config(EvalConfig, path, overrides)


@dataclass
class LeaderboardConfig:
    """Keys of `gceval leaderboard` (each flag sets one)."""

    out: str = key("reports", help="folder for leaderboard.md, .html, .csv, .json and figures/")
    seed: int = key(0, help="seed of the bootstrap resamples (confidence intervals, paired tests)")
    bootstrap: int = key(2000, help="bootstrap resamples of the confidence intervals (paired tests use 5x)")
    ground_truth: str | None = key(None, help="the protocol render the pictures are drawn from (default: the one the "
                                              "first run's summary names)")

    def validate(self) -> None:
        if self.bootstrap < 100:
            raise ValueError(f"key 'bootstrap': at least 100 resamples, got {self.bootstrap}")
