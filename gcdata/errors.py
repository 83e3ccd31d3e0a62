"""The toolkit's error types, in one place.

Every error a user can cause (a bad file, a bad config key, an unwritable output, a damaged dataset) is a
:class:`GcdataError` whose message names the file or key and the reason in one line. Batch commands record it as
that asset's failure and go on; anything else that escapes a job is a bug and is reported with its traceback.
Callers branch on these types, never on message text.
"""
from __future__ import annotations


class GcdataError(ValueError):
    """A user-facing error: one line naming the file (or key) and the reason."""


class ConfigError(GcdataError):
    """A config file or override that does not fit the schema; the message names the file and the key."""


class AssetError(GcdataError):
    """An asset that cannot be used; the message names the file and the reason."""


class PointCloudWithoutFaces(AssetError):
    """An asset file that holds points but no triangles (a point cloud given where a mesh is needed)."""


class ImageReadError(GcdataError):
    """An image file that cannot be read; the message names the file and the reason."""


class LayoutError(GcdataError):
    """A dataset folder that is incomplete or inconsistent; the message names the file and the reason."""


class CollisionError(LayoutError):
    """An output folder that already holds a different asset under the same id."""


class OutputError(GcdataError):
    """An output that cannot be written (read-only place, a path under a file, a full disk)."""


class OutsideRootError(LayoutError):
    """A path from a file or a name that would leave the root it must stay in (:mod:`gcdata.paths`)."""


class LockedError(OutputError):
    """An output folder another running command is writing to (:mod:`gcdata.locking`); the message names it."""
