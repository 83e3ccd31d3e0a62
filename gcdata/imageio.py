"""The one place files are written atomically, and images read and written: PNG (8-bit sRGB, optional alpha) and
float32 EXR.

Writes are atomic: the file is written under a hidden temporary name in the same folder (``.NAME.XXXX.tmp.EXT``)
and renamed into place, so a killed run never leaves a half-written file under the final name; what a kill leaves
behind is swept by :func:`sweep_temp_files`. Files get the permissions of the process umask (as ``open`` would give
them), not mkstemp's owner-only 0600. A write that fails (read-only place, a path under a file, a full disk) raises
:class:`OutputError` naming the path. Every reader raises :class:`ImageReadError` naming the file and the reason.
"""
from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ImageReadError, OutputError


def _file_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_FILE_MODE = _file_mode()  # read once: os.umask can only be read by setting it
TEMP_MARK = ".tmp"


def _output_error(path: Path, e: OSError) -> OutputError:
    return OutputError(f"{path}: cannot write ({e.strerror or e})")


@contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path``; on success rename it onto ``path``, on error remove it.

    Any OSError on the way (no space, read-only, a parent that is a file) becomes :class:`OutputError`."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMP_MARK + path.suffix, dir=path.parent)
        os.close(fd)
    except OSError as e:
        raise _output_error(path, e) from None
    try:
        yield Path(tmp)
        os.chmod(tmp, _FILE_MODE)
        os.replace(tmp, path)
    except BaseException as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(e, OSError):
            raise _output_error(path, e) from None
        raise


def ensure_dir(path: str | os.PathLike) -> Path:
    """Create folder ``path`` (and its parents) or raise :class:`OutputError` naming it."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise _output_error(path, e) from None
    return path


def link_or_copy(src: str | os.PathLike, dst: str | os.PathLike) -> None:
    """Put the bytes of ``src`` at ``dst`` atomically: a hard link where both are on one file system (no extra
    space), else a copy."""
    import shutil

    try:
        if os.path.samefile(src, dst):
            return  # already a link to these bytes (rename() onto the same inode would do nothing, leaving the temp)
    except OSError:
        pass
    with atomic_path(dst) as tmp:
        try:
            os.unlink(tmp)
            os.link(src, tmp)
        except OSError:
            shutil.copyfile(src, tmp)


def is_temp_file(path: Path) -> bool:
    """Whether ``path`` is a temporary file left by :func:`atomic_path` (hidden, ``.tmp`` before the suffix)."""
    name = path.name
    return name.startswith(".") and TEMP_MARK + path.suffix in name and name.endswith(path.suffix)


def sweep_temp_files(folder: str | os.PathLike, recursive: bool = True) -> int:
    """Remove the temporary files a killed writer left under ``folder`` (in it only, unless ``recursive``);
    returns how many. Call it only on a folder no other writer is using."""
    n = 0
    folder = Path(folder)
    if not folder.is_dir():
        return 0
    for p in (folder.rglob(".*") if recursive else folder.glob(".*")):
        if p.is_file() and is_temp_file(p):
            try:
                p.unlink()
                n += 1
            except OSError:
                pass
    return n


class WriteBehind:
    """Runs file writes on background threads while the caller goes on (the next view renders while this one is
    encoded and written: PNG and EXR encoding release the GIL). At most ``in_flight`` writes run at once, each on its
    own thread: :meth:`submit` first waits for the oldest when that many are in flight, so memory stays bounded; an
    error of a write is raised by a later :meth:`submit` or by :meth:`close`, so nothing fails silently. Use as a
    context manager; leaving it waits for the last write.

    Threads, not processes: the arrays are handed over without copying. One write in flight gains 1.2x on 2 cores
    (6 views of 512 px at 16 spp: 103 -> 86 ms per view); ``gcdata render`` keeps two, because with rays through the
    box at a few samples a view's files (~35 ms of encoding) took longer than its render (``benchmarks/render_speed.py``).
    What each write puts in its files does not depend on the order the threads run in."""

    def __init__(self, in_flight: int = 1):
        from collections import deque
        from concurrent.futures import ThreadPoolExecutor

        self._in_flight = max(1, int(in_flight))
        self._pool = ThreadPoolExecutor(self._in_flight, thread_name_prefix="gcdata-write")
        self._pending: deque = deque()

    def submit(self, fn, *args, **kwargs):
        """Run ``fn(*args, **kwargs)`` behind the caller, once fewer than ``in_flight`` writes are running; returns
        its Future."""
        while len(self._pending) >= self._in_flight:
            self._pending.popleft().result()
        future = self._pool.submit(fn, *args, **kwargs)
        self._pending.append(future)
        return future

    def wait(self) -> None:
        """Block until every write in flight is done; re-raise the first error (the others are still waited for)."""
        first = None
        while self._pending:
            try:
                self._pending.popleft().result()
            except BaseException as e:  # noqa: BLE001 -- re-raised below, once the rest are done
                first = first or e
        if first is not None:
            raise first

    def close(self) -> None:
        try:
            self.wait()
        finally:
            self._pool.shutdown(wait=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:  # already failing: finish the write in flight (its own error would hide the first one)
            try:
                self.close()
            except Exception:  # noqa: BLE001
                pass
        return False


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_npy(path: str | os.PathLike, array: np.ndarray) -> None:
    """An array as a ``.npy`` file (no pickles), atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.save(f, np.ascontiguousarray(array), allow_pickle=False)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    write_bytes_atomic(path, text.encode("utf-8"))


# -- colour ------------------------------------------------------------------------------------------------------
def linear_to_srgb(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def srgb_to_linear(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4))


def to_uint8(x: np.ndarray) -> np.ndarray:
    """Floats in [0, 1] -> uint8 with rounding (not truncation). Non-finite values are a bug upstream: ValueError,
    never a silent cast."""
    a = np.asarray(x, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{int((~np.isfinite(a)).sum())} NaN or infinite values in an image being written")
    return np.clip(np.rint(a * 255.0), 0, 255).astype(np.uint8)


# -- PNG -----------------------------------------------------------------------------------------------------------
def write_png(path: str | os.PathLike, image: np.ndarray) -> None:
    """Write uint8 (H,W), (H,W,3) or (H,W,4) or floats in [0, 1] (values stored as given: pass sRGB-encoded data)."""
    from PIL import Image

    a = np.asarray(image)
    if a.dtype != np.uint8:
        a = to_uint8(a)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    mode: Any = {2: "L", 3: {3: "RGB", 4: "RGBA"}}.get(a.ndim)
    if isinstance(mode, dict):
        mode = mode.get(a.shape[2])
    if mode is None:
        raise ValueError(f"cannot write an image of shape {a.shape} as PNG ({path})")
    with atomic_path(path) as tmp:
        # No timestamps or other varying chunks: the same pixels give the same bytes.
        Image.fromarray(a, mode=mode).save(tmp, format="PNG", compress_level=3)  # 3: ~2x faster than 6, ~10% larger


def _spng_decode(data: bytes):
    """libspng (``pyspng``, 2-3x faster than Pillow here, the same pixels) for the PNGs the toolkit writes: 8-bit
    grey, RGB or RGBA (IHDR bit depth 8, colour type 0/2/6); None for anything else or without pyspng."""
    if len(data) < 26 or data[:8] != b"\x89PNG\r\n\x1a\n" or data[24] != 8 or data[25] not in (0, 2, 6):
        return None
    try:
        import pyspng
    except ImportError:
        return None
    try:
        return pyspng.load(data)
    except Exception:  # noqa: BLE001 -- damaged: Pillow decodes it again and names the reason
        return None


def read_png(path: str | os.PathLike, data: bytes | None = None) -> np.ndarray:
    """Read an 8-bit image as uint8 (H,W), (H,W,3) or (H,W,4); palette/LA images are expanded. ``data``: the file's
    bytes already in memory (a shard member), ``path`` then only names it in errors; those decode with libspng where
    it is installed (the ``stream`` extra) and the PNG is plain 8-bit, else with Pillow."""
    import io

    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    im: Image.Image  # the opened file, then its conversion
    if data is not None:
        fast = _spng_decode(data)
        if fast is not None:
            return fast
    try:
        with Image.open(path if data is None else io.BytesIO(data)) as im:
            im.load()
            if im.mode in ("P", "PA"):
                im = im.convert("RGBA" if "transparency" in im.info or im.mode == "PA" else "RGB")
            elif im.mode == "LA":
                im = im.convert("RGBA")
            elif im.mode in ("I;16", "I", "F"):
                raise ImageReadError(f"{path}: {im.mode} images are not 8-bit; expected an 8-bit PNG/JPEG")
            elif im.mode not in ("L", "RGB", "RGBA"):
                im = im.convert("RGB")
            return np.asarray(im).copy()
    except FileNotFoundError:
        raise ImageReadError(f"{path}: file not found") from None
    except (UnidentifiedImageError, OSError, SyntaxError) as e:
        raise ImageReadError(f"{path}: not a readable image ({e})") from None


def write_png16(path: str | os.PathLike, image: np.ndarray) -> None:
    """Write a (H,W) array of integers in [0, 65535] as a 16-bit greyscale PNG (label maps: exact, lossless)."""
    from PIL import Image

    a = np.asarray(image)
    if a.ndim != 2 or not np.issubdtype(a.dtype, np.integer) or (a.size and (a.min() < 0 or a.max() > 65535)):
        raise ValueError(f"a 16-bit PNG takes (H,W) integers in [0, 65535], got {a.dtype} {a.shape} ({path})")
    with atomic_path(path) as tmp:
        Image.fromarray(np.ascontiguousarray(a, dtype=np.uint16)).save(tmp, format="PNG", compress_level=3)


def read_png16(path: str | os.PathLike) -> np.ndarray:
    """Read a 16-bit greyscale PNG (:func:`write_png16`) as uint16 (H,W); an 8-bit greyscale one is widened."""
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    try:
        with Image.open(path) as im:
            im.load()
            if im.mode not in ("I;16", "I", "L"):
                raise ImageReadError(f"{path}: a {im.mode} image, expected a 16-bit greyscale PNG")
            a = np.asarray(im)
    except FileNotFoundError:
        raise ImageReadError(f"{path}: file not found") from None
    except (UnidentifiedImageError, OSError, SyntaxError) as e:
        raise ImageReadError(f"{path}: not a readable image ({e})") from None
    if a.min(initial=0) < 0 or a.max(initial=0) > 65535:
        raise ImageReadError(f"{path}: values outside [0, 65535]")
    return a.astype(np.uint16)


# The colours transparent pixels are composited over, by name: PairDataset and gceval's image metrics share them,
# so training inputs and scored images agree (stored sRGB values in [0, 1]).
BACKGROUNDS = {"white": (1.0, 1.0, 1.0), "black": (0.0, 0.0, 0.0)}


def composite_over(rgba: np.ndarray, background: float | tuple | str = 1.0) -> np.ndarray:
    """Straight-alpha RGBA floats in [0, 1] (stored sRGB values) over ``background`` (a colour, or a name of
    :data:`BACKGROUNDS`): (H,W,3) float64, ``c * a + bg * (1 - a)``. The one compositing rule of the toolkit's float64
    paths (image files read for metrics, scored renders, contact sheets); :class:`gcdata.dataset.PairDataset` computes
    the same rule in float32 on its hot path."""
    a = np.asarray(rgba, np.float64)
    colour = BACKGROUNDS[background] if isinstance(background, str) else background
    bg = np.broadcast_to(np.asarray(colour, dtype=np.float64), (3,))
    # channel by channel on contiguous buffers: the same float64 operations in the same order as the broadcast
    # expression (the same bits), ~3x faster than numpy's loops over a trailing axis of 3
    alpha = np.ascontiguousarray(a[..., 3])
    inv = 1.0 - alpha
    out = np.empty(a.shape[:-1] + (3,), np.float64)
    for c in range(3):
        x = a[..., c] * alpha
        x += bg[c] * inv
        out[..., c] = x
    return out


def unit_float(a8: np.ndarray) -> np.ndarray:
    """8-bit values -> float64 in [0, 1] (``a / 255``): the one decode of stored images for scoring, so that a
    prediction and a ground truth holding the same bytes become the same floats (PSNR inf, LPIPS 0)."""
    a8 = np.asarray(a8)
    if a8.dtype != np.uint8:
        raise ValueError(f"expected 8-bit image values, got dtype {a8.dtype}")
    return a8.astype(np.float64) / 255.0


def read_rgb_float(path: str | os.PathLike, background: float | tuple = 1.0, with_alpha: bool = False):
    """Read an 8-bit image as float RGB in [0, 1] (sRGB values as stored), alpha composited over ``background``.

    With ``with_alpha`` also return the alpha channel (ones where the file has none)."""
    a = unit_float(read_png(path))
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    alpha = np.ones(a.shape[:2])
    if a.shape[2] == 4:
        alpha = a[..., 3]
        a = composite_over(a, background)
    return (a, alpha) if with_alpha else a


# -- EXR -----------------------------------------------------------------------------------------------------------
def write_exr(path: str | os.PathLike, channels: dict[str, np.ndarray]) -> None:
    """Write float32 channels to a ZIP-compressed scanline EXR. A (H,W,3) array becomes channels NAME.R/G/B... as
    OpenEXR names them; a (H,W) array one channel named as given (use 'Z' for depth, 'Y' for masks)."""
    import OpenEXR

    out = {}
    for name, arr in channels.items():
        a = np.ascontiguousarray(arr, dtype=np.float32)
        if a.ndim not in (2, 3):
            raise ValueError(f"EXR channel {name!r} must be (H,W) or (H,W,C), got {a.shape} ({path})")
        out[name] = a
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with atomic_path(path) as tmp:
        try:
            OpenEXR.File(header, out).write(str(tmp))
        except RuntimeError as e:  # OpenEXR reports a failed write (full disk, ...) as RuntimeError
            reason = str(e).rsplit(".", 2)[-2].strip() if str(e).count(".") >= 2 else str(e)
            raise OutputError(f"{path}: cannot write ({reason})") from None


def read_exr(path: str | os.PathLike, data: bytes | None = None) -> dict[str, np.ndarray]:
    """All channels of an EXR as float32 arrays (RGB groups as (H,W,3)). ``data``: the file's bytes already in memory
    (``path`` then only names it in errors)."""
    import io

    import OpenEXR

    path = Path(path)
    if data is None and not path.is_file():
        raise ImageReadError(f"{path}: file not found")
    try:
        with OpenEXR.File(str(path) if data is None else io.BytesIO(data)) as f:
            return {k: np.asarray(v.pixels, dtype=np.float32).copy() for k, v in f.channels().items()}
    except Exception as e:  # OpenEXR raises bare RuntimeError/OSError for corrupt or truncated files
        raise ImageReadError(f"{path}: not a readable EXR ({e})") from None


def read_exr_channel(path: str | os.PathLike, name: str, data: bytes | None = None) -> np.ndarray:
    ch = read_exr(path, data)
    if name not in ch:
        raise ImageReadError(f"{path}: no channel {name!r} (has {', '.join(sorted(ch))})")
    return ch[name]
