"""Keys of ``configs/eval.yaml``: the evaluation run, the protocol it scores under, and the options methods take.

Every ``gceval run`` flag sets one of these keys (flags are derived from the dataclasses, as for ``gcdata``).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Literal

from gcdata.config import Config, key, load_config, to_dict
from gcdata.errors import ConfigError
from gcdata.engine import EngineOptions
from gcdata.progressive import ProgressiveConfig
from gcdata.render.scene import SamplerName
from gcdata.trajectory import LoopTrajectory



@dataclass
class ProtocolConfig(Config):
    """The conditions of the benchmark (GarmentCrafter's Table 1 and NVS table), recorded in every summary; ``name``
    selects the protocol's views (:mod:`gceval.protocol`)."""

    name: str = key("garmentcrafter-v1", flag="--protocol",
                    help="the protocol: a registered name (`gceval protocols`) or a protocol YAML file (its input "
                         "view and view sets)")
    resolution: int = key(512, help="ground-truth and scored image size, pixels", ge=16, le=4096)
    spp: int = key(24, help="samples per pixel of the ground truth (multijitter at 24: two seeds agree to >= 43 dB "
                            "PSNR on the shared assets; independent at 64, the earlier choice, to >= 41.6 at 1.8x the "
                            "time)", ge=1)
    sampler: SamplerName = key("multijitter", help="sample generator of the ground truth (gcdata render's --sampler)")
    fov_deg: float = key(40.0, help="horizontal field of view of every view, degrees", gt=0, lt=180)
    camera_distance: float = key(2.0, help="camera distance from the origin, normalised units", gt=0)
    background: Literal["white", "black"] = key("white", help="colour every image is composited over before the "
                                                              "image metrics: white or black")
    albedo_samples: int = key(4, help="rays per pixel axis when rendering a reconstruction (unlit, box filter)", ge=1)
    chamfer_samples: int = key(100_000, help="surface samples of the Chamfer distance", ge=1)
    fscore_threshold: float = key(0.01, help="F-score distance threshold, normalised units", gt=0)

    def validate(self) -> None:
        self.definition()  # an unknown name, or a bad file, is named now

    def definition(self):
        """The :class:`gceval.protocol.Protocol` that ``name`` selects."""
        from .protocol import get_protocol

        return get_protocol(self.name)

    def render_settings(self) -> dict:
        """The `gcdata render` keys of the protocol's ground truth (everything else at the render defaults). Its
        lighting is the uniform white environment, whatever the training renders use: the protocol's figures were
        measured under it, and it does not favour a method that bakes one lighting into its colours. Its RGB rays
        cover the whole frame (``rays_in_box`` off, unlike the render default): the same image in expectation as
        rays through the box, but the noise draw its figures were measured with."""
        tables = self.definition().view_tables()
        return {"resolution": self.resolution, "spp": self.spp, "sampler": self.sampler, "fov_deg": self.fov_deg,
                "camera_distance": self.camera_distance, "trajectories": list(tables), "view_tables": tables,
                "random_views": 0, "max_rotation_deg": 0.0, "lighting": "uniform", "random_lighting": False,
                "rays_in_box": False}

    def settings(self) -> dict:
        """What scores depend on (the resume fingerprint, the summary): the keys, with the protocol's views in place
        of its name for a file protocol (the default protocol's record stays as it was before protocols could be
        chosen, so earlier results resume)."""
        from .protocol import DEFAULT_PROTOCOL

        d = to_dict(self)
        name = d.pop("name")
        if name != DEFAULT_PROTOCOL:
            p = self.definition()
            d["protocol"] = {"name": p.name, "input_view": p.input_view, "view_tables": p.view_tables()}
        return json.loads(json.dumps(d))  # tuples as lists: the same before and after a JSON round trip


@dataclass
class OursOptions(Config):
    """The options of `ours` (and `oracle`): its completers, trajectory and random views."""

    completer: str = key("classical", help="completer family of `ours`: classical, learned or oracle (sets the three "
                                           "below)")
    image_completer: str | None = key(None, help="image completer f_img: a name or module:Class (default: the "
                                                 "family's)")
    depth_completer: str | None = key(None, help="depth completer f_depth: a name or module:Class")
    depth_estimator: str | None = key(None, help="initial depth estimator I0 -> D0: a name or module:Class")
    learned_silhouette: Literal["free", "within_base"] = key(
        "free", help="learned f_img: the view's garment is the network's silhouette (free) or that silhouette inside "
                     "the classical one (within_base: it may remove pixels, not add them); free scored better on the "
                     "validation garments")
    learned_weights: str | None = key(None, help="learned completers: folder holding f_img.onnx and f_depth.onnx "
                                                 "(default: the weights shipped with gceval)")
    proxy_front: Literal["auto", "inflation", "d0"] = key(
        "auto", help="`ours`: the shape prior's front surface, which the classical completers (and the learned ones' "
                     "base) project into every view: the inflated silhouette's, or the input view's estimated depth "
                     "D_0 with the inflation's thickness behind it (auto: D_0 where the depth estimator is not the "
                     "inflation's own front, so a learned or the oracle's D_0 shapes every view)")
    trajectory: LoopTrajectory = key("zigzag", help="`ours`: zigzag or circular")
    step_deg: float = key(60.0, help="`ours`: trajectory step, degrees (30, 60, 90, 120)", gt=0, le=180)
    random_views: int = key(4, help="`ours`: random views completed after the trajectory", ge=0)
    random_elevation_deg: tuple[float, float] = key((-30.0, 60.0), help="`ours`: elevation range of random views",
                                                    ge=-90, le=90)
    # carving on: a completer's guess that floats where the input view saw empty space (in front of the garment or
    # outside its silhouette) is not merged. The classical and oracle completers never put points there (their
    # results are unchanged); the simulator (gcdata simulate), which replays inference on the exact depth, keeps
    # ProgressiveConfig's default (off), so datasets are unchanged.
    progressive: ProgressiveConfig = key(help="`ours`: the progressive engine's measures",
                                         factory=lambda: ProgressiveConfig(carve_new_points=True))


@dataclass
class ShapePriorOptions(Config):
    """The classical shape prior (the inflated silhouette): the classical completers of `ours` and `mirror`."""

    proxy_thickness: float = key(0.8, help="classical shape prior: depth of the inflated silhouette relative to a "
                                           "round cross-section", gt=0)
    proxy_stride: int = key(2, help="classical shape prior: pixels between proxy vertices", ge=1)


@dataclass
class MeshingOptions(Config):
    """Screened Poisson meshing of a cloud (:mod:`gceval.meshing`): `ours`, and the evaluator where a method gives
    points only."""

    poisson_depth: int | None = key(None, help="Screened Poisson octree depth (default: 8 for `ours`, whose completed "
                                               "clouds gain nothing from 9; 9 where the evaluator meshes a point-only "
                                               "method's cloud, such as the oracle's exact one)", ge=1, le=16)
    poisson_iters: int = key(8, help="Screened Poisson solver iterations per level", ge=1)
    trim_distance: float = key(3.0, help="Poisson vertices farther than this many median point spacings from every "
                                         "point are removed (0: off)", ge=0)
    density_trim: float = key(0.0, help="fraction of Poisson vertices with the lowest Poisson density also removed",
                              ge=0, lt=1)
    color_subdivisions: int | None = key(None, help="midpoint subdivisions of the Poisson mesh, whose vertices then "
                                                    "take the nearest point's colour; 0: Poisson's vertex colours "
                                                    "(default: 1 for `ours`, 0 where the evaluator meshes)", ge=0, le=3)
    min_component_fraction: float = key(0.02, help="connected components with fewer faces than this fraction of "
                                                   "the largest are removed", ge=0, le=1)


@dataclass
class ImportedOutputsOptions(Config):
    """Outputs made elsewhere (`precomputed`, `command`)."""

    max_faces: int = key(2_000_000, help="`precomputed`, `command`: a predicted mesh with more faces is refused",
                         ge=1)


@dataclass
class PrecomputedOptions(ImportedOutputsOptions):
    """`precomputed`: another system's outputs read from a folder."""

    pred: str | None = key(None, help="`precomputed`: folder of another system's outputs (PRED/ASSET/...)")


@dataclass
class CommandOptions(ImportedOutputsOptions):
    """`command`: another system run per asset in its own environment."""

    command: str | None = key(None, help="`command`: the command line run per asset in its own environment, with "
                                         "{input}, {output} and {asset} replaced (docs/baselines.md)")
    command_env: list[str] = key(help="`command`: KEY=VALUE entries added to the subprocess environment",
                                 factory=list)

    def validate(self) -> None:
        for e in self.command_env:
            if "=" not in e or not e.partition("=")[0]:
                raise ValueError(f"key 'options.command_env': entries are KEY=VALUE, got {e!r}")


@dataclass
class MethodOptions(CommandOptions, PrecomputedOptions, MeshingOptions, ShapePriorOptions, OursOptions):
    """The options of the built-in methods, one section each (:class:`OursOptions`, :class:`ShapePriorOptions`,
    :class:`MeshingOptions`, :class:`PrecomputedOptions`, :class:`CommandOptions`; a method names the sections it
    reads in ``option_sections``): the ``options`` keys of ``configs/eval.yaml`` and the flags of `gceval run`. A
    plug-in method gets them too, and declares options of its own in an ``Options`` dataclass. (The bases are listed
    last section first: a dataclass orders inherited keys from the last base.)"""


@dataclass
class EvalConfig(EngineOptions):
    """Keys of ``configs/eval.yaml`` (every `gceval run` flag sets one of them)."""


    # one worker per core: an asset's work is mostly single-threaded (Screened Poisson, numpy), so two assets at once
    # use a second core that one would leave idle (benchmarks/pipeline_speed.py)
    workers: int = key(0, help="parallel worker processes (1: one; 0: one per CPU core, at most one per asset; ray: "
                               "tasks in flight, 0 = as many as the cluster's CPUs allow)", ge=0)
    method: str = key("ours", help="method name (`gceval methods` lists them) or module:Class")
    name: str | None = key(None, help="results folder name under OUT (default: from the method and its options)")
    assets: str | None = key(None, help="folder of garment files; default: the embedded sample garments")
    data: str | None = key(None, help="a protocol render made earlier (instead of --assets)")
    split: str = key("auto", help="assets evaluated: auto = the test split of the --data/--assets folder's "
                                  "splits.json when it has one, else all; a splits.json path (its test split); none")
    out: str = key("results", help="results folder")
    force: bool = key(False, help="re-evaluate assets whose results are complete")
    seed: int = key(0, help="seeds the methods' random choices and the metric samples")
    method_timeout_s: float = key(1800.0, help="a method call running longer fails its asset, seconds", gt=0)
    align: Literal["none", "similarity"] = key("none", help="none, or similarity: scale, rotation and offset of each "
                                                            "output estimated against the ground truth (a protocol "
                                                            "variant: 'aligned to the ground truth', never ranked "
                                                            "beside unaligned runs)")
    frame: str | None = key(None, help="JSON file with a known 4x4 applied to the outputs: {\"matrix\": ...} for "
                                       "every asset and/or {\"assets\": {ASSET: ...}} (docs/baselines.md)")
    benchmark: str | None = key(None, help="a test-set manifest (`gceval benchmark create`, or `samples` for the "
                                           "built-in one): every file of --assets is checked against it first")
    options: MethodOptions = key(help="options of the methods", factory=MethodOptions)
    method_option: list[str] = key(help="the method's own options, KEY=VALUE each (values as YAML scalars), for a "
                                        "method that declares them (its Options dataclass; `gceval run --method NAME "
                                        "--help` lists them)", factory=list)
    protocol: ProtocolConfig = key(help="the protocol (--protocol: its views) and the conditions it is scored under",
                                   factory=ProtocolConfig)

    def validate(self) -> None:
        super().validate()
        if self.assets and self.data:
            raise ValueError("keys 'assets' and 'data': give one or the other")
        if self.name is not None:
            from gcdata.paths import safe_component

            safe_component(self.name, "key 'name' (the run's results folder under --out)")
        if self.benchmark and self.data:
            raise ValueError("keys 'benchmark' and 'data': a manifest checks garment files (--assets or the "
                             "samples), not a render")

    def method_options(self):
        """The method's own options (its ``Options`` dataclass, from ``method_option``), or None for a method that
        declares none; ConfigError naming the key when an entry is malformed, unknown or invalid."""
        import yaml

        from gcdata.config import from_mapping

        from .methods import METHODS

        cls = getattr(METHODS.load(self.method), "Options", None)
        values: dict = {}
        for entry in self.method_option:
            k, eq, v = entry.partition("=")
            if not eq or not k.strip():
                raise ConfigError(f"key 'method_option': entries are KEY=VALUE, got {entry!r}")
            try:
                values[k.strip()] = yaml.safe_load(v) if v.strip() else ""
            except yaml.YAMLError:
                values[k.strip()] = v
        if cls is None:
            if values:
                raise ConfigError(f"key 'method_option': method {self.method!r} declares no options of its own "
                                  f"(got {', '.join(sorted(values))}); its options are the --options flags")
            return None
        return from_mapping(cls, values, f"method {self.method!r} option (--method-option)")

    def run_name(self) -> str:
        """The results folder name: ``name`` or the method plus the options that make it a variant."""
        if self.name:
            return self.name
        from .methods import METHODS

        base = self.method.rpartition(":")[2] if ":" in self.method else self.method
        # the method's class names its own variants (Method.variant_name); a bad spec is named here, first
        variant = getattr(METHODS.load(self.method), "variant_name", None)  # a plug-in factory may have none
        parts = [base, *(variant(self.options, MethodOptions()) if callable(variant) else [])]
        if self.align != "none":
            parts.append("aligned")
        return "-".join(parts)

    def method_settings(self) -> dict:
        """What the results of a run depend on, beyond the assets (for resume checks and the summary)."""
        from .metrics.table import TABLE_NAMES

        own = self.method_options()
        out = {"method": self.method, "options": to_dict(self.options), "protocol": self.protocol.settings(),
               **({"method_options": to_dict(own)} if own is not None else {}),  # only where a method declares them
               "seed": self.seed,
               # the metric set: a finished asset scored without a metric added since is evaluated again
               "metrics": {t: list(self.protocol.definition().table_keys(t)) for t in TABLE_NAMES}}
        if self.align != "none" or self.frame:  # only then, so that earlier runs' results stay valid
            from .align import read_frame_file

            out["alignment"] = {"align": self.align, "frame": read_frame_file(self.frame)["sha256"] if self.frame
                                else None}
        return out


def load_eval_config(path=None, overrides: dict | None = None) -> EvalConfig:
    return load_config(EvalConfig, path, overrides)


@dataclass
class LeaderboardConfig(Config):
    """Keys of `gceval leaderboard` (each flag sets one)."""

    out: str = key("reports", help="folder for leaderboard.md, .html, .csv, .json and figures/")
    seed: int = key(0, help="seed of the bootstrap resamples (confidence intervals, paired tests)")
    bootstrap: int = key(2000, help="bootstrap resamples of the confidence intervals (paired tests use 5x)", ge=100)
    ground_truth: str | None = key(None, help="the protocol render the pictures are drawn from (default: the one the "
                                              "first run's summary names)")
    views: list[str] = key(help="views of the comparison figures and error maps (protocol view names; default: "
                                "every other novel view from the second -- eval6_001, eval6_003, eval6_005)",
                           factory=list)
    latex_ci: Literal["pm", "brackets"] = key("pm", help="confidence intervals in leaderboard.tex: pm (± the larger "
                                                          "half-width) or brackets ([low, high])")
    viewer_asset: str | None = key(None, help="asset shown in the page's 3D viewer (default: the first common one)")
    workers: int = key(0, help="processes drawing the per-asset figures (0: one per CPU core, at most one per asset; "
                               "1: in this process); the figures' bytes do not depend on it", ge=0)
