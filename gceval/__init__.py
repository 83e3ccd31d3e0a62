"""gceval: metrics, method runners and leaderboard reports for single-view 3D garment reconstruction.

``from gceval import run_eval, image_metrics, chamfer``: the main entry points, imported on first use (module
``__getattr__``), so ``import gceval`` stays cheap."""
from gcdata.lazy import lazy_exports

__version__ = "0.1.0"

_EXPORTS = {"run_eval": "gceval.run", "image_metrics": "gceval.metrics", "chamfer": "gceval.metrics"}
__all__ = ["__version__", *_EXPORTS]
__getattr__, __dir__ = lazy_exports(__name__, globals(), _EXPORTS)
