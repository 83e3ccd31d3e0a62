"""Learned completers: small U-Nets trained on `gcdata simulate` pairs (``gceval train-completers``), run with
onnxruntime (no torch at inference).

Two networks, both fully convolutional, working at a fixed internal size S (the model's ``input_size``, e.g. 96 px;
inputs are resized to S x S at the completer boundary and outputs back, known pixels are kept at full resolution).
Each network *corrects the classical completer* (:mod:`.classical`, the inflated-silhouette shape prior): the
classical answer for the view (its "base") is an input, and the network's output is a residual added to that base
where nothing is known. The output head starts at zero, so an untrained network *is* the classical completer, and
training can only move it where the data says (a few hundred CPU steps then suffice; a network that must first
learn to copy its inputs would need far more). Composition: :func:`compose_image`, :func:`compose_depth` (the same
functions in training, on torch tensors, and at inference, on numpy arrays at full resolution).

* ``f_img`` (:class:`LearnedImageCompleter`): I'_i (warped RGB over white), its known mask, I_0 (over white), the
  classical base (colours over white, and its silhouette), and the pose pi_0 -> pi_i as 12 constant channels
  (R row-major, T / camera distance) -> an RGB residual and a silhouette-logit residual (the base silhouette
  contributes +-:data:`SILHOUETTE_BIAS`). The known pixels of I'_i are kept; the view's mask is logit > 0 or known.
* ``f_depth`` (:class:`LearnedDepthCompleter`): I_i (over white), its mask, D'_i as an offset from the reference
  depth z_ref (the z-depth of the world origin in that camera: every protocol garment is centred there), the known
  mask, and the classical base depth (offset from z_ref, and where it is defined) -> a depth-offset residual. D'_i
  is kept where known. :class:`LearnedDepthEstimator` (I_0 -> D_0) is the same model with nothing known and the
  inflated silhouette's front as its base -- or, where the weights folder holds ``d_0.onnx``, a network of the same
  layout trained for D_0 alone, on input views (``benchmarks/d0_views.py``).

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

FORMAT = "gceval-learned-completer/2"  # 2: residual on the classical base (1: plain U-Nets)
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
IMAGE_INPUTS = ("warped_r", "warped_g", "warped_b", "known", "anchor_r", "anchor_g", "anchor_b",
                "base_r", "base_g", "base_b", "base_mask",
                *(f"R{i}{j}" for i in range(3) for j in range(3)), "Tx", "Ty", "Tz")
IMAGE_POSE_START = 11  # the pose channels come last (training stores the other channels and broadcasts the pose)
IMAGE_OUTPUTS = ("residual_r", "residual_g", "residual_b", "silhouette_logit_residual")
DEPTH_INPUTS = ("rgb_r", "rgb_g", "rgb_b", "mask", "known_depth_offset", "known", "base_depth_offset", "base_valid")
DEPTH_OUTPUTS = ("depth_offset_residual",)
SILHOUETTE_BIAS = 2.0  # the base silhouette's share of the silhouette logit (inside +2, outside -2)
#: d_0: a network for D_0 alone (f_depth's layout, trained on input views with nothing known); a weights folder
#: without one uses f_depth for D_0
LAYOUTS = {"f_img": (IMAGE_INPUTS, IMAGE_OUTPUTS), "f_depth": (DEPTH_INPUTS, DEPTH_OUTPUTS),
           "d_0": (DEPTH_INPUTS, DEPTH_OUTPUTS)}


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


def image_inputs(warped_rgb, known, anchor_rgb, pose, base_rgb, base_mask) -> np.ndarray:
    """f_img's input (23,S,S) from (S,S,3) colours (the warped one anywhere, shown white where not known; the base
    over white), the known and base masks (S,S) and the pose channels (12,)."""
    known, base_mask = np.asarray(known, bool), np.asarray(base_mask, bool)
    w = np.where(known[..., None], warped_rgb, 1.0).astype(np.float32).transpose(2, 0, 1)
    a = np.asarray(anchor_rgb, np.float32).transpose(2, 0, 1)
    b = np.where(base_mask[..., None], base_rgb, 1.0).astype(np.float32).transpose(2, 0, 1)
    h, wd = known.shape
    p = np.broadcast_to(np.asarray(pose, np.float32)[:, None, None], (12, h, wd))
    return np.concatenate([w, known[None].astype(np.float32), a, b, base_mask[None].astype(np.float32),
                           p]).astype(np.float32)


def depth_inputs(rgb, mask, known_depth, known, z_ref: float, base_depth, base_valid) -> np.ndarray:
    """f_depth's input (8,S,S): the view's colours over white, its mask, D' - z_ref where known (else 0), known,
    the base depth - z_ref where valid (else 0), base valid."""
    mask, known, base_valid = np.asarray(mask, bool), np.asarray(known, bool), np.asarray(base_valid, bool)
    c = np.where(mask[..., None], rgb, 1.0).astype(np.float32).transpose(2, 0, 1)
    z = np.float32(z_ref)
    off = np.where(known, np.asarray(known_depth, np.float32) - z, 0.0).astype(np.float32)
    boff = np.where(base_valid, np.asarray(base_depth, np.float32) - z, 0.0).astype(np.float32)
    f = lambda m: m[None].astype(np.float32)
    return np.concatenate([c, f(mask), off[None], f(known), boff[None], f(base_valid)])


def compose_image(x, y):
    """f_img's answer from its input x (..., 23, S, S) and the network's residual y (..., 4, S, S): (rgb (..., 3, S, S)
    = the base plus the residual where not known, silhouette logit (..., S, S)). numpy arrays or torch tensors; at
    inference x and y are the full-resolution base and the upsampled residual."""
    known, base, base_mask = x[..., 3, :, :], x[..., 7:10, :, :], x[..., 10, :, :]
    rgb = base + (1.0 - known)[..., None, :, :] * y[..., 0:3, :, :]
    return rgb, y[..., 3, :, :] + SILHOUETTE_BIAS * (2.0 * base_mask - 1.0)


def compose_depth(x, y):
    """f_depth's answer, the z-depth offset from z_ref (..., S, S): the base offset plus the residual where not known
    (the known offset there). numpy arrays or torch tensors."""
    known, known_off, base_off = x[..., 5, :, :], x[..., 4, :, :], x[..., 6, :, :]
    return known * known_off + (1.0 - known) * (base_off + y[..., 0, :, :])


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
    """The ``kind`` model (f_img, f_depth or d_0) of a weights folder (default: the packaged weights), loaded once."""
    folder = Path(folder) if folder else WEIGHTS_DIR
    key = (kind, str(folder.resolve()), threads)
    if key not in _MODELS:
        _MODELS[key] = OnnxModel(folder / f"{kind}.onnx", kind, threads)
    return _MODELS[key]


def _options_folder(options):
    return getattr(options, "learned_weights", None)


def _camera_distance(camera) -> float:
    return float(np.linalg.norm(camera.center))


def classical_base(anchor: Anchor, step, options=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The classical completers' answer for step i (what the networks correct): (rgb (H,W,3), mask (H,W), z-depth
    (H,W), 0 where the prior has none). Training calls this on the pairs, inference on the engine's steps."""
    from .classical import ClassicalDepthCompleter, ClassicalImageCompleter

    image, depth = ClassicalImageCompleter(options), ClassicalDepthCompleter(options)
    image.begin(anchor)
    depth.begin(anchor)
    rgb, mask = image.complete_image(step)
    return rgb, mask, depth.complete_depth(step, rgb, np.ones_like(mask))


def anchor_base(anchor: Anchor, options=None) -> np.ndarray:
    """The classical D_0 (the inflated silhouette's front, 0 outside it): the base of the learned D_0."""
    from .classical import proxy_for

    return proxy_for(anchor, options).front_depth


def depth_net_inputs(size: int, rgb, mask, base_depth, z_ref: float, known_depth=None, known=None) -> np.ndarray:
    """f_depth's input (8, size, size) for a full-resolution view: colours over white outside ``mask``, the mask, the
    known depth D' (nothing known when None) and the base depth, each shrunk to the network's size as at the
    completer boundary."""
    h, w = mask.shape
    known = np.zeros((h, w), bool) if known is None else np.asarray(known, bool)
    known_depth = np.zeros((h, w), np.float32) if known_depth is None else np.asarray(known_depth, np.float32)
    base_depth = np.asarray(base_depth, np.float32)
    rgb_s = resize(np.where(mask[..., None], rgb, 1.0), size)
    mask_s = resize(mask.astype(np.float32), size) >= 0.5
    kd_s, known_s = resize_masked(known_depth, known, size)
    bd_s, bv_s = resize_masked(base_depth, base_depth > 0, size)
    return depth_inputs(rgb_s, mask_s, kd_s, known_s, z_ref, bd_s, bv_s)


def predict_depth(model: OnnxModel, camera, rgb, mask, base_depth, known_depth=None, known=None) -> np.ndarray:
    """Full-resolution z-depth of a view from its colours and mask, the classical base depth (0 where it has none)
    and the known depth D' where there is one; D' kept there."""
    h, w = mask.shape
    z_ref = reference_depth(camera.c2w)
    known = np.zeros((h, w), bool) if known is None else np.asarray(known, bool)
    known_depth = np.zeros((h, w), np.float32) if known_depth is None else np.asarray(known_depth, np.float32)
    base_depth = np.asarray(base_depth, np.float32)
    base_valid = base_depth > 0
    s = model.size
    y = model(depth_net_inputs(s, rgb, mask, base_depth, z_ref, known_depth, known))
    y = resize(y[0], h)[None] if (h, w) != (s, s) else y
    full = depth_inputs(rgb, mask, known_depth, known, z_ref, base_depth, base_valid)
    depth = compose_depth(full, y) + np.float32(z_ref)
    depth = np.where(known, known_depth, depth)
    return np.where(mask, depth, 0.0).astype(np.float32)


def predict_image(model: OnnxModel, warped_rgb, known, anchor_rgb, pose, base_rgb, base_mask,
                  silhouette: str = "free"):
    """Full-resolution (rgb (H,W,3) in [0, 1], mask (H,W)) of a view: the network at its size, its residual
    upsampled onto the full-resolution base; the known pixels kept. ``silhouette``: ``within_base`` keeps the
    network's silhouette inside the base's (it removes pixels, never adds them), ``free`` takes it as it is."""
    h = known.shape[0]
    s = model.size
    warped_s, known_s = resize_masked_rgb(warped_rgb, known, s)
    base_s = resize(np.where(base_mask[..., None], base_rgb, 1.0), s)
    base_mask_s = resize(base_mask.astype(np.float32), s) >= 0.5
    y = model(image_inputs(warped_s, known_s, resize(anchor_rgb, s), pose, base_s, base_mask_s))
    y = resize(y.transpose(1, 2, 0), h).transpose(2, 0, 1) if h != s else y
    rgb, logit = compose_image(image_inputs(warped_rgb, known, np.zeros_like(base_rgb), pose, base_rgb, base_mask), y)
    mask = logit > 0.0
    if silhouette == "within_base":
        mask &= base_mask
    mask |= known
    rgb = np.where(known[..., None], warped_rgb, np.clip(rgb.transpose(1, 2, 0), 0.0, 1.0))
    return np.where(mask[..., None], rgb, 0.0).astype(np.float32), mask


def _over_white(image: np.ndarray) -> np.ndarray:
    a = image[..., 3:4]
    return image[..., :3] * a + (1.0 - a)


class LearnedDepthEstimator(DepthEstimator):
    """D_0 = f_depth on I_0 with nothing known (or the folder's ``d_0`` network, where it has one), correcting the
    inflated silhouette's front (the input view's alpha > 0.5 is its mask)."""

    def __init__(self, options=None):
        self.options = options
        folder = _options_folder(options)
        kind = "d_0" if (Path(folder) if folder else WEIGHTS_DIR).joinpath("d_0.onnx").is_file() else "f_depth"
        self.model = load_model(kind, folder)

    def estimate(self, anchor: Anchor) -> tuple[np.ndarray, np.ndarray]:
        mask = anchor.image[..., 3] > 0.5
        base = anchor_base(anchor, self.options)
        return predict_depth(self.model, anchor.camera, _over_white(anchor.image), mask, base), mask


class LearnedImageCompleter(ImageCompleter):
    """I_i = f_img(I'_i, known, I_0, the classical base, R_i, T_i); the known pixels of I'_i kept."""

    def __init__(self, options=None):
        self.options = options
        self.model = load_model("f_img", _options_folder(options))

    def complete_image(self, step):
        base_rgb, base_mask, _ = classical_base(self.anchor, step, self.options)
        pose = pose_channels(step.R, step.T, _camera_distance(self.anchor.camera))
        return predict_image(self.model, step.warped.rgb, step.warped.mask, _over_white(self.anchor.image), pose,
                             base_rgb, base_mask, getattr(self.options, "learned_silhouette", "free"))


class LearnedDepthCompleter(DepthCompleter):
    """D_i = f_depth(I_i, mask, D'_i, known, the classical base depth), D'_i kept where known."""

    def __init__(self, options=None):
        self.options = options
        self.model = load_model("f_depth", _options_folder(options))

    def complete_depth(self, step, rgb, mask):
        _, _, base = classical_base(self.anchor, step, self.options)
        return predict_depth(self.model, step.view.camera, rgb, mask, base, step.warped.depth, step.warped.mask)
