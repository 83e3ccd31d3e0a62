"""Path confinement: nothing is read or written outside the root it belongs to, whatever a file or a name says.

Two checks, used wherever a path comes from data rather than from the command line:

* :func:`safe_component` -- a name that becomes one folder or file name under a root (a run name, an asset id from
  a file): one path component, not ``.``/``..``, no separator, no NUL, not hidden, not absolute;
* :func:`confine` -- a path read from a file (``cameras.json`` file names, ``index.jsonl`` paths, a summary's run
  name joined to an output root): resolved (symbolic links followed, ``..`` collapsed) and refused unless it stays
  inside the resolved root.

Both raise :class:`gcdata.errors.OutsideRootError` naming what the path is (``what``: the file and key it came
from) and the path as given. The rule is stated in ``docs/conventions.md`` (Confinement).
"""
from __future__ import annotations

import functools
import os
import reprlib
from pathlib import Path

from .errors import OutsideRootError

__all__ = ["OutsideRootError", "safe_component", "confine", "is_inside", "check_separate", "short"]


_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxtuple, _SHORT.maxdict, _SHORT.maxset = 3, 6, 6, 4, 6
_SHORT.maxstring = _SHORT.maxother = 80


def short(value, limit: int = 80) -> str:
    """``repr(value)`` bounded (:mod:`reprlib`: a few entries per level, a few levels, long strings cut) and cut to
    ``limit`` characters: error messages quote what a file said, never megabytes of it, nor the time to print it."""
    text = _SHORT.repr(value)
    return text if len(text) <= limit else f"{text[:limit]}..."


def safe_component(name, what: str) -> str:
    """``name`` if it can be one file or folder name under a root, else :class:`OutsideRootError` naming ``what``."""
    if not isinstance(name, str) or not name:
        raise OutsideRootError(f"{what}: must be a non-empty name, got {short(name)}")
    bad = None
    if name in (".", ".."):
        bad = "is not a name"
    elif "/" in name or "\\" in name or (os.altsep and os.altsep in name):
        bad = "holds a path separator"
    elif "\x00" in name:
        bad = "holds a NUL character"
    elif name.startswith("."):
        bad = "starts with '.' (hidden names are the toolkit's own temporary files)"
    elif Path(name).is_absolute() or Path(name).drive:
        bad = "is an absolute path"
    if bad:
        raise OutsideRootError(f"{what}: {short(name)} {bad}; it must be one plain folder name")
    return name


def is_inside(path: str | os.PathLike, root: str | os.PathLike) -> bool:
    """Whether ``path`` is ``root`` or lies under it, both resolved (symbolic links followed)."""
    p, r = os.path.realpath(path), os.path.realpath(root)
    return p == r or p.startswith(r.rstrip(os.sep) + os.sep)


@functools.lru_cache(maxsize=1024)
def _resolved_root(root: str) -> str:
    """A root resolved once per process (a dataset reader confines every file it opens to the same root)."""
    return os.path.realpath(root)


def confine(root: str | os.PathLike, path: str | os.PathLike, what: str) -> Path:
    """``path`` (relative paths are taken from ``root``) resolved, if it lies inside ``root`` (resolved too), else
    :class:`OutsideRootError`: ``WHAT: PATH leaves ROOT``. The root itself is not a place inside it."""
    if not isinstance(path, (str, os.PathLike)) or "\x00" in os.fspath(path):
        raise OutsideRootError(f"{what}: {short(path)} is not a path")
    root_s = os.fspath(root)
    r = _resolved_root(root_s) if os.path.isabs(root_s) else os.path.realpath(root_s)  # relative: depends on the cwd
    p = os.path.realpath(os.path.join(r, path))
    if not p.startswith(r.rstrip(os.sep) + os.sep):
        lexical = os.path.normpath(os.path.join(r, path))
        via = f" (through a symbolic link, to {p})" if lexical.startswith(r.rstrip(os.sep) + os.sep) else ""
        raise OutsideRootError(f"{what}: {short(os.fspath(path))} leaves {root}{via} (paths must stay inside it)")
    return Path(p)


def check_separate(inputs, out: str | os.PathLike, output_inside_input: str = "excluded") -> None:
    """:class:`OutputError` unless output folder ``out`` and ``inputs`` (files or folders) are apart: an output
    that is an input, or an input inside the output (its writes would replace what it reads), is refused; an output
    inside an input folder is refused too, unless the command keeps it out of its input scan
    (``output_inside_input="excluded"``: render) rather than ``"refused"`` (simulate: it reads the whole folder)."""
    from .errors import OutputError

    for src in inputs:
        if is_inside(out, src) and os.path.realpath(out) == os.path.realpath(src):
            raise OutputError(f"the output folder {out} is the input {src}; write into another "
                              f"folder")
        if is_inside(src, out):
            raise OutputError(f"the input {src} lies inside the output folder {out}; write into "
                              f"another folder")
        if output_inside_input == "refused" and is_inside(out, src):
            raise OutputError(f"the output folder {out} lies inside the input folder {src}; write "
                              f"into another folder")
