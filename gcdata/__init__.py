"""gcdata: ground-truth renders and progressive-NVS training pairs for single-view 3D garment reconstruction.

``from gcdata import render_dataset, simulate_dataset, PairDataset``: the main entry points, imported on first use
(module ``__getattr__``), so ``import gcdata`` stays cheap and loads neither Mitsuba nor the simulator."""
__version__ = "0.1.0"

_EXPORTS = {"render_dataset": "gcdata.render.job", "simulate_dataset": "gcdata.simulate.job",
            "PairDataset": "gcdata.dataset"}
__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    if name in _EXPORTS:
        import importlib

        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'gcdata' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_EXPORTS])
