"""Learned completers: small U-Nets trained on `gcdata simulate` pairs (``gceval train-completers``), run with
onnxruntime (no torch at inference).

Two networks, both fully convolutional, working at a fixed internal size S (the model's ``input_size``, e.g. 128 px;
inputs are resized to S x S at the completer boundary and outputs back, known pixels are kept at full resolution):

* ``f_img`` (:class:`LearnedImageCompleter`): I'_i (warped RGB over white), its known mask, I_0 (over white) and the
  pose pi_0 -> pi_i as 12 constant channels (R row-major, T / camera distance) -> RGB (sigmoid) and a silhouette
  logit. The known pixels of I'_i are kept; the view's mask is the silhouette > 0.5 or known.
* ``f_depth`` (:class:`LearnedDepthCompleter`): I_i (over white), its mask, D'_i as an offset from the reference
  depth z_ref (the z-depth of the world origin in that camera: every protocol garment is centred there) and the
  known mask -> the z-depth offset from z_ref. The prediction is shifted onto D'_i by the median offset over the
  known pixels (the paper aligns its depth to D'_i; the engine then fits scale and shift on the overlap), and D'_i
  itself is kept where known. :class:`LearnedDepthEstimator` (I_0 -> D_0) is the same model with nothing known.

The channel layouts below (:data:`IMAGE_INPUTS`, :data:`DEPTH_INPUTS`) are the contract between training and
inference: :func:`image_inputs` and :func:`depth_inputs` build them from numpy arrays in both, and each ONNX file
stores its layout, input size and format version in its metadata, checked on load (:func:`load_model`).

Weights: the package ships ``gceval/completers/weights/{f_img,f_depth}.onnx`` and ``MODEL_CARD.md``
(``benchmarks/train_completers.py`` makes them); ``--learned-weights DIR`` names another folder of the same two
files (for instance a ``gceval train-completers`` run's ``export/``).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gcdata.errors import GcdataError

from . import Anchor, DepthCompleter, DepthEstimator, ImageCompleter

FORMAT = "gceval-learned-completer/1"
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
IMAGE_INPUTS = ("warped_r", "warped_g", "warped_b", "known", "anchor_r", "anchor_g", "anchor_b",
                *(f"R{i}{j}" for i in range(3) for j in range(3)), "Tx", "Ty", "Tz")
IMAGE_OUTPUTS = ("r", "g", "b", "silhouette_logit")
DEPTH_INPUTS = ("rgb_r", "rgb_g", "rgb_b", "mask", "known_depth_offset", "known")
DEPTH_OUTPUTS = ("depth_offset",)
LAYOUTS = {"f_img": (IMAGE_INPUTS, IMAGE_OUTPUTS), "f_depth": (DEPTH_INPUTS, DEPTH_OUTPUTS)}
MIN_ALIGN_PX = 20  # fewest known pixels for the depth shift fit


class WeightsError(GcdataError):
    """A learned completer's weights file that is missing, unreadable or made for other inputs."""


# -- the channel layouts (shared by training and inference) -------------------------------------------------------
def reference_depth(c2w: np.ndarray) -> float:
    """z_ref: the z-depth of the world origin in a camera (OpenCV camera-to-world 4x4)."""
    c2w = np.asarray(c2w, np.float64)
    return float(np.dot(-c2w[:3, 3], c2w[:3, 2]))


def pose_channels(R: np.ndarray, T: np.ndarray, distance: float) -> np.ndarray:
    """The pose embedding (12,): R row-major and T in camera distances."""
    return np.concatenate([np.asarray(R, np.float32).reshape(9),
                           np.asarray(T, np.float32).reshape(3) / np.float32(distance)]).astype(np.float32)


def image_inputs(warped_rgb, known, anchor_rgb, pose) -> np.ndarray:
    """f_img's input (19,S,S) from (S,S,3) colours (the warped one anywhere, shown white where not known), the known
    mask (S,S) and the pose channels (12,)."""
    known = np.asarray(known, bool)
    w = np.where(known[..., None], warped_rgb, 1.0).astype(np.float32).transpose(2, 0, 1)
    a = np.asarray(anchor_rgb, np.float32).transpose(2, 0, 1)
    h, wd = known.shape
    p = np.broadcast_to(np.asarray(pose, np.float32)[:, None, None], (12, h, wd))
    return np.concatenate([w, known[None].astype(np.float32), a, p]).astype(np.float32)


def depth_inputs(rgb, mask, known_depth, known, z_ref: float) -> np.ndarray:
    """f_depth's input (6,S,S): the view's colours over white, its mask, D' - z_ref where known (else 0), known."""
    mask, known = np.asarray(mask, bool), np.asarray(known, bool)
    c = np.where(mask[..., None], rgb, 1.0).astype(np.float32).transpose(2, 0, 1)
    off = np.where(known, np.asarray(known_depth, np.float32) - np.float32(z_ref), 0.0).astype(np.float32)
    return np.concatenate([c, mask[None].astype(np.float32), off[None], known[None].astype(np.float32)])


# -- resizing at the completer boundary -----------------------------------------------------------------------------
def resize(x: np.ndarray, size: int, smooth: bool = True) -> np.ndarray:
    """(H,W) or (H,W,C) float -> (size,size[,C]) with PIL (box filter when shrinking, bilinear when growing)."""
    from PIL import Image

    x = np.asarray(x, np.float32)
    if x.shape[0] == size and x.shape[1] == size:
        return x
    shrink = size < x.shape[0]
    flt = (Image.Resampling.BOX if shrink else Image.Resampling.BILINEAR) if smooth else Image.Resampling.NEAREST
    chans = [x] if x.ndim == 2 else [x[..., c] for c in range(x.shape[2])]
    out = [np.asarray(Image.fromarray(np.ascontiguousarray(c), mode="F").resize((size, size), flt), np.float32)
           for c in chans]
    return out[0] if x.ndim == 2 else np.stack(out, axis=-1)


def resize_masked(values: np.ndarray, mask: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Shrink masked values: (mean of the masked values per output pixel, output mask = covered at least half)."""
    m = resize(np.asarray(mask, np.float32), size)
    v = resize(np.where(mask, values, 0.0), size)
    keep = m >= 0.5
    return np.where(keep, v / np.maximum(m, 1e-6), 0.0).astype(np.float32), keep


def resize_masked_rgb(rgb: np.ndarray, mask: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`resize_masked` of every channel of (H,W,3) colours: ((size,size,3), mask (size,size))."""
    chans = [resize_masked(rgb[..., c], mask, size) for c in range(rgb.shape[-1])]
    return np.stack([c[0] for c in chans], -1), chans[0][1]


# -- ONNX models -----------------------------------------------------------------------------------------------------
def _metadata(sess) -> dict:
    return dict(sess.get_modelmeta().custom_metadata_map)


class OnnxModel:
    """One network: an onnxruntime session with fixed threads (deterministic), checked against its layout."""

    def __init__(self, path: Path, kind: str, threads: int = 1):
        import onnxruntime as ort

        self.path, self.kind = Path(path), kind
        if not self.path.is_file():
            raise WeightsError(f"{self.path}: weights file not found (make them with `gceval train-completers` or "
                               f"benchmarks/train_completers.py)")
        so = ort.SessionOptions()
        so.intra_op_num_threads = threads
        so.inter_op_num_threads = 1
        so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        so.log_severity_level = 3
        try:
            self.session = ort.InferenceSession(str(self.path), so, providers=["CPUExecutionProvider"])
        except Exception as e:  # onnxruntime raises its own exception types for unreadable files
            raise WeightsError(f"{self.path}: not a readable ONNX model ({' '.join(str(e).split())[:200]})") from None
        meta = _metadata(self.session)
        inputs, outputs = LAYOUTS[kind]
        if meta.get("format") != FORMAT:
            raise WeightsError(f"{self.path}: weights of another format version ({meta.get('format')!r}; this "
                               f"gceval reads {FORMAT!r})")
        if meta.get("kind") != kind:
            raise WeightsError(f"{self.path}: a {meta.get('kind')!r} model where {kind!r} is needed")
        if json.loads(meta.get("inputs", "[]")) != list(inputs) or json.loads(meta.get("outputs", "[]")) != list(outputs):
            raise WeightsError(f"{self.path}: channel layout differs from this gceval's {kind} layout")
        try:
            self.size = int(meta["input_size"])
        except (KeyError, ValueError):
            raise WeightsError(f"{self.path}: no input_size in the model's metadata") from None
        shape = self.session.get_inputs()[0].shape
        if len(shape) != 4 or shape[1] != len(inputs) or shape[2] != self.size or shape[3] != self.size:
            raise WeightsError(f"{self.path}: the network takes {shape}, not (N, {len(inputs)}, {self.size}, "
                               f"{self.size}) as its metadata says")
        self.metadata = meta
        self._in = self.session.get_inputs()[0].name

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """(C,S,S) -> (C_out,S,S)."""
        return self.session.run(None, {self._in: np.ascontiguousarray(x[None], np.float32)})[0][0]


_MODELS: dict[tuple, OnnxModel] = {}


def load_model(kind: str, folder: str | Path | None = None, threads: int = 1) -> OnnxModel:
    """The ``kind`` model (f_img or f_depth) of a weights folder (default: the packaged weights), loaded once."""
    folder = Path(folder) if folder else WEIGHTS_DIR
    key = (kind, str(folder.resolve()), threads)
    if key not in _MODELS:
        _MODELS[key] = OnnxModel(folder / f"{kind}.onnx", kind, threads)
    return _MODELS[key]


def _options_folder(options):
    return getattr(options, "learned_weights", None)


def _camera_distance(camera) -> float:
    return float(np.linalg.norm(camera.center))


def predict_depth(model: OnnxModel, camera, rgb, mask, known_depth=None, known=None) -> np.ndarray:
    """Full-resolution z-depth of a view from its colours and mask (and the known depth D' where there is one),
    aligned to D' by the median offset over the known pixels, D' kept there."""
    h, w = mask.shape
    z_ref = reference_depth(camera.c2w)
    known = np.zeros((h, w), bool) if known is None else np.asarray(known, bool)
    known_depth = np.zeros((h, w), np.float32) if known_depth is None else np.asarray(known_depth, np.float32)
    s = model.size
    rgb_s = resize(np.where(mask[..., None], rgb, 1.0), s)
    mask_s = resize(mask.astype(np.float32), s) >= 0.5
    kd_s, known_s = resize_masked(known_depth, known, s)
    out = model(depth_inputs(rgb_s, mask_s, kd_s, known_s, z_ref))[0]
    depth = resize(out, h) + np.float32(z_ref) if (h, w) != (s, s) else out + np.float32(z_ref)
    if known.sum() >= MIN_ALIGN_PX:
        depth = depth + np.float32(np.median(known_depth[known] - depth[known]))
    depth = np.where(known, known_depth, depth)
    return np.where(mask, depth, 0.0).astype(np.float32)


class LearnedDepthEstimator(DepthEstimator):
    """D_0 = f_depth on I_0 with nothing known (the input view's alpha > 0.5 is its mask)."""

    def __init__(self, options=None):
        self.model = load_model("f_depth", _options_folder(options))

    def estimate(self, anchor: Anchor) -> tuple[np.ndarray, np.ndarray]:
        mask = anchor.image[..., 3] > 0.5
        rgb = anchor.rgb * anchor.image[..., 3:4] + (1.0 - anchor.image[..., 3:4])  # over white, as in training
        return predict_depth(self.model, anchor.camera, rgb, mask), mask


class LearnedImageCompleter(ImageCompleter):
    """I_i = f_img(I'_i, known, I_0, R_i, T_i); the known pixels of I'_i kept at full resolution."""

    def __init__(self, options=None):
        self.model = load_model("f_img", _options_folder(options))

    def begin(self, anchor: Anchor) -> None:
        super().begin(anchor)
        a = anchor.image[..., 3:4]
        self._anchor_s = resize(anchor.rgb * a + (1.0 - a), self.model.size)

    def complete_image(self, step):
        cam = step.view.camera
        h = cam.height
        s = self.model.size
        known = step.warped.mask
        warped_s, known_s = resize_masked_rgb(step.warped.rgb, known, s)
        pose = pose_channels(step.R, step.T, _camera_distance(self.anchor.camera))
        out = self.model(image_inputs(warped_s, known_s, self._anchor_s, pose))
        rgb = resize(out[:3].transpose(1, 2, 0), h)
        logit = resize(out[3], h)
        mask = (logit > 0.0) | known
        rgb = np.where(known[..., None], step.warped.rgb, np.clip(rgb, 0.0, 1.0))
        return np.where(mask[..., None], rgb, 0.0).astype(np.float32), mask


class LearnedDepthCompleter(DepthCompleter):
    """D_i = f_depth(I_i, mask, D'_i, known), aligned to D'_i, D'_i kept where known."""

    def __init__(self, options=None):
        self.model = load_model("f_depth", _options_folder(options))

    def complete_depth(self, step, rgb, mask):
        return predict_depth(self.model, step.view.camera, rgb, mask, step.warped.depth, step.warped.mask)
