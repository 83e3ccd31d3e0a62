"""The learned parts of the reference pipeline, each behind its own small interface and registry.

GarmentCrafter's progressive loop needs three models; here each is a plug-in:

* a **depth estimator** I_0 -> D_0 (:class:`DepthEstimator`): the input view's depth, which seeds the cloud P_0;
* an **image completer** f_img(I'_i, I_0, R_i, T_i) -> I_i (:class:`ImageCompleter`): the full view i from the
  warped partial view, the anchor view and the relative pose (GarmentCrafter's diffusion model);
* a **depth completer** f_depth(D'_i, I_i) -> D_i (:class:`DepthCompleter`): the full depth of view i.

:class:`CompletionPipeline` composes an image and a depth completer into the progressive engine's
``CompletionModel``. Every completer first gets :meth:`begin` with the asset's :class:`Anchor` (its input view),
then one call per step with the engine's :class:`gcdata.progressive.StepInput` (``warped``: I'_i, D'_i and the
known mask as a SplatResult; ``anchor_rgb``: I_0; ``R``, ``T``: the pose pi_0 -> pi_i; ``view.camera``: pi_i).
Images are stored sRGB in [0, 1] (H,W,3), depths z-depth in normalised units, masks bool.

Built-in families (``--completer``): ``classical`` (no learning: a silhouette-inflation shape prior and library
routines, :mod:`.classical`), ``learned`` (small U-Nets trained on gcdata's pairs, run as ONNX with onnxruntime,
:mod:`.learned`) and ``oracle`` (the ground truth, :mod:`.oracle`). To add a trained model, write a class
with the method(s) below and name it ``--image-completer mypkg.module:MyDiffusion`` (or register it in the
entry-point group ``gceval.image_completers``; likewise ``gceval.depth_completers``, ``gceval.depth_estimators``);
``examples/plugin_completer.py`` is a complete example that the tests run.
"""
from __future__ import annotations

import abc
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from gcdata.camera import Camera
from gcdata.progressive import Completion, StepInput

from ..registry import Registry

if TYPE_CHECKING:
    from ..methods import GroundTruth

FAMILIES = ("classical", "oracle", "learned")
IMAGE_COMPLETERS = Registry("image completer", "gceval.image_completers", {
    "classical": "gceval.completers.classical:ClassicalImageCompleter",
    "oracle": "gceval.completers.oracle:GroundTruthImageCompleter",
    "learned": "gceval.completers.learned:LearnedImageCompleter"}, requires="complete_image")
DEPTH_COMPLETERS = Registry("depth completer", "gceval.depth_completers", {
    "classical": "gceval.completers.classical:ClassicalDepthCompleter",
    "oracle": "gceval.completers.oracle:GroundTruthDepthCompleter",
    "learned": "gceval.completers.learned:LearnedDepthCompleter"}, requires="complete_depth")
DEPTH_ESTIMATORS = Registry("depth estimator", "gceval.depth_estimators", {
    "classical": "gceval.completers.classical:InflationDepthEstimator",
    "oracle": "gceval.completers.oracle:GroundTruthDepthEstimator",
    "learned": "gceval.completers.learned:LearnedDepthEstimator"}, requires="estimate")


@dataclass
class Anchor:
    """What every completer may know about an asset: its input view (and, for the oracle only, the ground truth)."""

    image: np.ndarray  # (H,W,4) stored sRGB, straight alpha
    camera: Camera
    seed: int
    depth: np.ndarray | None = None  # D_0, once estimated
    mask: np.ndarray | None = None  # the garment in I_0 (alpha > 0.5, and where D_0 is defined)
    ground_truth: GroundTruth | None = None  # only for a method with uses_ground_truth
    cache: dict = field(default_factory=dict)  # shared by the completers of one asset (e.g. a shape prior)

    @property
    def rgb(self) -> np.ndarray:
        return self.image[..., :3]


class DepthEstimator(abc.ABC):
    """I_0 -> D_0: the z-depth of the input view's garment pixels."""

    uses_ground_truth = False

    @abc.abstractmethod
    def estimate(self, anchor: Anchor) -> tuple[np.ndarray, np.ndarray]:
        """(depth (H,W) float32 z-depth, mask (H,W) bool where it is defined)."""


class ImageCompleter(abc.ABC):
    """f_img(I'_i, I_0, R_i, T_i) -> I_i."""

    uses_ground_truth = False

    def begin(self, anchor: Anchor) -> None:
        self.anchor = anchor

    @abc.abstractmethod
    def complete_image(self, step: StepInput) -> tuple[np.ndarray, np.ndarray]:
        """(rgb (H,W,3) stored sRGB in [0, 1], mask (H,W) bool: the garment in view i)."""


class DepthCompleter(abc.ABC):
    """f_depth(D'_i, I_i) -> D_i."""

    uses_ground_truth = False

    def begin(self, anchor: Anchor) -> None:
        self.anchor = anchor

    @abc.abstractmethod
    def complete_depth(self, step: StepInput, rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """Depth (H,W) z-depth of view i wherever ``mask`` (from the image completer) is set."""


class CompletionPipeline:
    """An image completer and a depth completer as the engine's ``CompletionModel``."""

    def __init__(self, image: ImageCompleter, depth: DepthCompleter):
        self.image, self.depth = image, depth

    def begin(self, anchor: Anchor) -> None:
        self.image.begin(anchor)
        self.depth.begin(anchor)

    def complete(self, step: StepInput) -> Completion:
        h, w = step.view.camera.height, step.view.camera.width
        rgb, mask = self.image.complete_image(step)
        rgb, mask = np.asarray(rgb, np.float32), np.asarray(mask, bool)
        if rgb.shape != (h, w, 3) or mask.shape != (h, w):
            raise ValueError(f"image completer {type(self.image).__name__} returned rgb {rgb.shape} and mask "
                             f"{mask.shape} for a {w}x{h} view")
        depth = np.asarray(self.depth.complete_depth(step, rgb, mask), np.float32)
        if depth.shape != (h, w):
            raise ValueError(f"depth completer {type(self.depth).__name__} returned depth {depth.shape} for a "
                             f"{w}x{h} view")
        bad = mask & ~(np.isfinite(depth) & (depth > 0))
        mask = mask & ~bad  # no depth, no point: the pixel stays unknown
        return Completion(np.clip(np.nan_to_num(rgb), 0.0, 1.0), np.where(mask, depth, 0.0).astype(np.float32), mask)
