"""Training of the learned completers (``gceval train-completers``): torch, in the optional ``train`` extra.

Nothing here is imported by the rest of gceval; inference runs the exported ONNX files with onnxruntime
(:mod:`gceval.completers.learned`). :func:`require_torch` turns a missing torch into one line naming the extra.
"""
from __future__ import annotations

from gcdata.errors import GcdataError

TRAIN_EXTRA_HINT = "pip install 'garmentcrafter-toolkit[train]' (torch==2.13.0 CPU wheels: pip install torch==2.13.0)"


class TrainingError(GcdataError):
    """A training run that cannot start or go on: the message names the file and the reason."""


def require_torch():
    """The torch module, or a :class:`TrainingError` naming the extra that provides it."""
    try:
        import torch
    except ImportError:
        raise TrainingError(f"training needs torch, which is not installed: {TRAIN_EXTRA_HINT}") from None
    return torch
