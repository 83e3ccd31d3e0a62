"""The one home of randomness: every random draw of the toolkit comes from a generator made here.

* :func:`asset_rng` -- one ``numpy.random.Generator`` per (global seed, asset, purpose). The asset is named by its
  *content key* (a hash of its file, :func:`gcdata.identity.content_key`), never by its id or its place in a batch,
  so an asset gets the same rotation, random views and render noise alone, inside its folder or in any batch.
* :func:`asset_seed` -- an integer seed (31 bits) for a consumer that takes a number (Mitsuba's sampler).
* :func:`named_rng` -- a generator per (seed, name) for data that is not an asset (the embedded samples' fabrics).

The draws themselves (angles, per-view seeds) are written to each output's metadata.
"""
from __future__ import annotations

import hashlib
import zlib

import numpy as np


def stable_hash(text: str) -> int:
    """A 63-bit integer hash of ``text`` that is the same in every process (Python's ``hash()`` is salted)."""
    return int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:8], "little") >> 1


def asset_rng(seed: int, asset_key: str, purpose: str) -> np.random.Generator:
    """Generator for one asset (its content key) and one purpose ('rotation', 'random-views', ...)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, stable_hash(asset_key) & 0xFFFFFFFFFFFF,
                                                         stable_hash(purpose) & 0xFFFFFFFF]))


def asset_seed(seed: int, asset_key: str, purpose: str) -> int:
    """A non-negative 31-bit integer seed drawn from :func:`asset_rng` (for APIs that take a number)."""
    return int(asset_rng(seed, asset_key, purpose).integers(0, 2**31 - 1))


def named_rng(seed: int, name: str) -> np.random.Generator:
    """Generator for a named piece of generated data (``"tshirt/body"``). CRC-32 of the name, as the embedded
    samples have always been drawn, so their published bytes stay the same."""
    return np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, zlib.crc32(name.encode())]))
