"""gcdata: ground-truth renders and progressive-NVS training pairs for single-view 3D garment reconstruction.

``from gcdata import render_dataset, simulate_dataset, PairDataset``: the main entry points, imported on first use
(module ``__getattr__``), so ``import gcdata`` stays cheap and loads neither Mitsuba nor the simulator."""
from .lazy import lazy_exports

__version__ = "0.1.0"

_EXPORTS = {"render_dataset": "gcdata.render.job", "simulate_dataset": "gcdata.simulate.job",
            "PairDataset": "gcdata.dataset"}
__all__ = ["__version__", *_EXPORTS]
__getattr__, __dir__ = lazy_exports(__name__, globals(), _EXPORTS)
