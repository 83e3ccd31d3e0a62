"""The progressive engine family: the loop (:mod:`.engine`), its error-reduction measures (:mod:`.measures`), the
forward warp (:mod:`.splat`, :mod:`.warp`) and the surfel clouds it accumulates (:mod:`.surfels`)."""
from .engine import Completion, CompletionModel, ProgressiveConfig, ProgressiveEngine, StepInput, StepRecord
from .splat import SplatResult, SplatSettings, splat
from .surfels import PointCloud
from .warp import CONSISTENCY_CONVENTION, consistency, warp_view

__all__ = ["Completion", "CompletionModel", "ProgressiveConfig", "ProgressiveEngine", "StepInput", "StepRecord",
           "SplatResult", "SplatSettings", "splat", "PointCloud", "CONSISTENCY_CONVENTION", "consistency", "warp_view"]
