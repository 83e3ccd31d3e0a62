"""gceval: metrics, method runners and leaderboard reports for single-view 3D garment reconstruction.

``from gceval import run_eval, image_metrics, chamfer``: the main entry points, imported on first use (module
``__getattr__``), so ``import gceval`` stays cheap."""
__version__ = "0.1.0"

_EXPORTS = {"run_eval": "gceval.run", "image_metrics": "gceval.metrics", "chamfer": "gceval.metrics"}
__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    if name in _EXPORTS:
        import importlib

        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'gceval' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_EXPORTS])
