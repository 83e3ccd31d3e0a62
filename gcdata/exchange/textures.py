"""One policy for every texture an asset references, and one decoder for every image format a texture may use.

References (an MTL's ``map_Kd``, a glTF image URI, a USD asset path) are allowed when they name a file inside the
*input root* -- the folder the user gave, or the asset's own folder when a file was given -- and never when they are
URLs or escape that root. Problems (a reference refused, a file missing, unreadable, truncated, not an image, too
large to decode safely) are collected as :class:`TextureProblem`, each naming the texture file and the reason; the
loader then either fails the asset (``strict``) or uses the material's colour and records the problem (``lenient``).

Images decode through Pillow fully (a truncated file fails here, not later) and convert to 8-bit sRGB RGB from any
mode: 16-bit and 32-bit greyscale (``I;16``, ``I``), float (``F``), palettes with or without transparency, greyscale
with alpha, CMYK, bilevel. Alpha is dropped (garment textures are opaque; coverage comes from the geometry).
"""
from __future__ import annotations

import io
import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

MAX_TEXTURE_PIXELS = 16384 * 16384  # a larger image is refused (a decompression bomb is a few bytes of PNG)
URL = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*://")


class TextureError(Exception):
    """One texture that cannot be used; the message is the reason (the file is named by the caller)."""


@dataclass(frozen=True)
class TextureProblem:
    file: str  # the texture as referenced, resolved where possible
    reason: str
    referenced_by: str  # the file that references it (MTL, glTF, USD, or the asset itself for embedded images)

    def message(self) -> str:
        return f"{self.file}: {self.reason} (referenced by {self.referenced_by})"

    def to_dict(self) -> dict:
        return {"file": self.file, "reason": self.reason, "referenced_by": self.referenced_by}


def image_to_rgb8(img) -> np.ndarray:
    """A Pillow image of any mode as uint8 sRGB (H, W, 3)."""

    mode = img.mode
    if mode in ("I;16", "I;16B", "I;16L", "I;16N"):
        a = np.asarray(img, dtype=np.uint16).astype(np.float64) / 65535.0
    elif mode == "I":
        a = np.asarray(img, dtype=np.int64).astype(np.float64)
        a = a / 65535.0 if a.max(initial=0) > 255 else a / 255.0  # 32-bit greyscale holds 16-bit PNG data
    elif mode == "F":
        a = np.asarray(img, dtype=np.float64)
        a = a if a.max(initial=0) <= 1.0 else a / 255.0
    else:
        if mode in ("P", "PA", "LA", "La", "RGBa", "RGBA", "CMYK", "YCbCr", "LAB", "HSV", "1", "L"):
            img = img.convert("RGBA" if mode in ("P", "PA", "LA", "La", "RGBa") else "RGB")
        elif mode != "RGB":
            img = img.convert("RGB")
        a = np.asarray(img)[..., :3]
        return np.ascontiguousarray(a, dtype=np.uint8)
    g = np.clip(np.rint(a * 255.0), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(np.repeat(g[..., None], 3, axis=-1))


def decode_texture(data: bytes) -> np.ndarray:
    """Image bytes -> uint8 sRGB (H, W, 3); TextureError with the reason for anything unusable."""
    from PIL import Image, UnidentifiedImageError

    if not data:
        raise TextureError("empty file")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(data)) as img:
                w, h = img.size
                if w * h > MAX_TEXTURE_PIXELS:
                    raise TextureError(f"{w}x{h} pixels, more than the {MAX_TEXTURE_PIXELS} a texture may have")
                img.load()
                return image_to_rgb8(img)
    except TextureError:
        raise
    except (Image.DecompressionBombError, Image.DecompressionBombWarning) as e:
        raise TextureError(f"refused as a decompression bomb ({e})") from None
    except UnidentifiedImageError:
        raise TextureError("not an image Pillow can read") from None
    except (OSError, SyntaxError, ValueError) as e:  # truncated or corrupt data
        raise TextureError(f"unreadable image ({' '.join(str(e).split())})") from None


@dataclass
class TexturePolicy:
    """Where references may point, and the problems met so far for one asset."""

    root: Path  # the input root
    problems: list[TextureProblem] = field(default_factory=list)

    def __post_init__(self):
        self.root = Path(self.root).resolve()

    def locate(self, base_dir: Path, ref: str) -> Path:
        """The file ``ref`` names, relative to ``base_dir``; TextureError if it is a URL, escapes the input root, or
        does not exist. Also tries the name's raw bytes (a name decoded from a legacy encoding)."""
        ref = ref.strip().strip('"')
        if URL.match(ref) or ref.lower().startswith("data:"):
            raise TextureError("a URL; only files inside the input folder are read")
        ref = ref.replace("\\", "/")
        candidates = [Path(base_dir) / ref]
        for enc in ("cp1252", "latin-1"):  # a name decoded from a legacy-encoded MTL, on disk as those bytes
            try:
                candidates.append(Path(os.fsdecode(os.path.join(os.fsencode(str(base_dir)), ref.encode(enc)))))
            except UnicodeEncodeError:
                pass
        for c in candidates:
            resolved = c.resolve()
            if not resolved.is_relative_to(self.root):
                raise TextureError(f"outside the input folder {self.root}; refused")
            if resolved.is_file():
                return resolved
        raise TextureError("file not found")

    def record(self, file, reason: str, referenced_by) -> None:
        self.problems.append(TextureProblem(str(file), reason, str(referenced_by)))


def decode_text(data: bytes) -> str:
    """The text of an OBJ/MTL/glTF file whatever its encoding: a BOM decides (UTF-8, UTF-16), else UTF-8, else
    Windows-1252 (with Latin-1 for its five undefined bytes) -- never a guess that depends on what is installed."""
    if data.startswith(b"\xef\xbb\xbf"):
        return data[3:].decode("utf-8", errors="replace")
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        return data.decode("utf-16", errors="replace")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        out = data.decode("cp1252", errors="surrogateescape")
        return re.sub("[\udc80-\udcff]", lambda m: chr(ord(m.group()) - 0xDC00), out)
