"""``gceval train-completers PAIRS... --out RUN``: trains f_img and f_depth on `gcdata simulate` pairs, exports ONNX.

Data: every pair of the PAIRS folders' ``train`` split (all pairs where a folder has no splits.json) read through
:class:`gcdata.dataset.PairDataset`, brought to the internal size and to the channel layouts of
:mod:`gceval.completers.learned` by the same functions inference uses; validation on their ``val`` split.

* f_img: L1 on the colour (the known pixels are the warped ones, so only the completed pixels learn) +
  ``silhouette_weight`` x binary cross-entropy of the silhouette logit against the target's coverage +
  ``lpips_weight`` x LPIPS (:class:`gceval.train.lpips_torch.TorchLPIPS`, the toolkit's own AlexNet weights);
* f_depth: masked L1 of the depth offset on the target's mask. ``anchor_fraction`` of its samples are anchor views
  with nothing known (what D_0 = the same model sees), the rest the pairs' (I_i, D'_i); half are mirrored
  left-right (a mirrored garment is a garment).

Determinism: torch seeded from ``seed`` before the networks are made, deterministic algorithms, a fixed thread
count; the batch of step k of model m is drawn from ``default_rng([seed, k, m])``, so a run resumed from its
checkpoint (written atomically every ``checkpoint_every`` steps: weights, Adam state, step, loss history) ends with
the same weights as one never interrupted.

RUN holds ``checkpoint.pt``, ``history.json`` (losses), ``loss_curve.png``, ``samples_{train,val}.npz`` (the pairs in
the networks' layouts, with their classical bases), and ``export/`` with ``f_img.onnx``,
``f_depth.onnx`` (format, kind, input size and channel layout in their metadata) and ``training.json``.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Literal

import numpy as np

from gcdata.config import key, to_dict
from gcdata.errors import GcdataError

from ..completers.learned import (FORMAT, IMAGE_POSE_START, LAYOUTS,
                                  anchor_base, classical_base, compose_depth, compose_image, depth_inputs,
                                  image_inputs, pose_channels, reference_depth, resize, resize_masked,
                                  resize_masked_rgb)
from . import TrainingError, require_torch

MODEL_NAMES = ("f_img", "f_depth")


@dataclass
class TrainConfig:
    """Keys of ``configs/train.yaml`` (every `gceval train-completers` flag sets one)."""


    out: str = key("run", help="run folder: checkpoint, history, loss curve, export/ (the ONNX files)")
    device: str = key("cpu", help="cpu or cuda (when torch sees a GPU)")
    seed: int = key(0, help="seeds the initial weights and every batch")
    threads: int = key(1, help="torch CPU threads (fixed: results depend on it; more than one only on an idle machine -- "
                                     "OpenMP barriers stall when the cores are shared)")
    input_size: int = key(96, help="internal image size of the networks, pixels (a multiple of 8)")
    widths: list[int] = key(help="channels of the U-Net levels", factory=lambda: [16, 32, 64, 128])
    models: list[str] = key(help="which networks to train: f_img, f_depth", factory=lambda: list(MODEL_NAMES))
    steps: int = key(300, help="optimiser steps per network")
    batch_size: int = key(8, help="samples per step")
    lr: float = key(0.003, help="Adam learning rate (linear warm-up, then cosine decay to 0)")
    warmup_steps: int = key(50, help="steps of the learning-rate warm-up")
    lpips_weight: float = key(0.2, help="f_img: weight of the LPIPS term")
    silhouette_weight: float = key(0.3, help="f_img: weight of the silhouette cross-entropy")
    anchor_fraction: float = key(0.25, help="f_depth: share of samples that are anchor views, nothing known (D_0)")
    base_front: Literal["inflation", "d0"] = key(
        "inflation", help="the shape prior's front in the pairs' classical bases: the inflated silhouette's, or the "
                          "anchor's D_0 from d0_weights' d_0.onnx (what `ours --completer learned` gives the networks "
                          "at inference with proxy_front auto)")
    d0_weights: str | None = key(None, help="base_front d0: folder holding d_0.onnx (default: the weights shipped "
                                            "with gceval)")
    log_every: int = key(25, help="a progress line every this many steps")
    checkpoint_every: int = key(100, help="steps between checkpoints (and at the end)")
    val_every: int = key(100, help="steps between validation passes (and at the end); 0 = only at the end")
    max_val_pairs: int = key(96, help="validation pairs used (the first of the val split)")
    force: bool = key(False, help="start over although RUN holds a checkpoint")

    def validate(self) -> None:
        if self.device not in ("cpu", "cuda"):
            raise ValueError(f"key 'device': cpu or cuda, got {self.device!r}")
        bad = [m for m in self.models if m not in MODEL_NAMES]
        if bad or not self.models:
            raise ValueError(f"key 'models': a list of {', '.join(MODEL_NAMES)}, got {self.models!r}")
        depth = len(self.widths) - 1
        if self.input_size < 16 or self.input_size % (2 ** depth):
            raise ValueError(f"key 'input_size': a multiple of {2 ** depth} (the U-Net's levels), at least 16, "
                             f"got {self.input_size}")
        for k in ("steps", "batch_size", "threads", "log_every", "checkpoint_every"):
            if getattr(self, k) < 1:
                raise ValueError(f"key '{k}': at least 1, got {getattr(self, k)}")
        if not (0.0 <= self.anchor_fraction <= 1.0):
            raise ValueError(f"key 'anchor_fraction': in [0, 1], got {self.anchor_fraction}")

    def settings(self) -> dict:
        """What the weights depend on (a checkpoint resumes only under the same settings)."""
        d = to_dict(self)
        for k in ("out", "force", "log_every", "val_every", "max_val_pairs", "checkpoint_every", "base_front",
                  "d0_weights"):
            d.pop(k)
        if self.base_front != "inflation":  # (inflation: the settings of runs made before base_front, which resume)
            d["base"] = base_tag(self.base_front, self.d0_weights)  # the D_0 network by its bytes, not its folder
        return d


def _d0_file(folder: str | None) -> Path:
    from ..completers.learned import WEIGHTS_DIR

    return (Path(folder) if folder else WEIGHTS_DIR) / "d_0.onnx"


def base_tag(front: str, d0_weights: str | None) -> str:
    """What the classical bases depend on beyond the pairs: the prior's front, and for d0 the D_0 network's sha256
    (its first 16 hex digits)."""
    if front == "inflation":
        return "inflation"
    path = _d0_file(d0_weights)
    if not path.is_file():
        raise TrainingError(f"{path}: no D_0 network here (base_front d0 needs d_0.onnx; make one with "
                            "benchmarks/d0_views.py)")
    return "d0:" + hashlib.sha256(path.read_bytes()).hexdigest()[:16]


# -- data ----------------------------------------------------------------------------------------------------------
@dataclass
class Samples:
    """One split of the pairs in the networks' layouts, at the internal size (float32, CHW)."""

    img_x: np.ndarray  # (N, 11, S, S): IMAGE_INPUTS without the pose (which comes last)
    pose: np.ndarray  # (N, 12)
    img_y: np.ndarray  # (N, 4, S, S): target rgb over white, target coverage
    dep_x: np.ndarray  # (N + A, 8, S, S): N pairs, then A anchor views (nothing known)
    dep_y: np.ndarray  # (N + A, 2, S, S): target depth offset, target mask
    n_pairs: int
    assets: list[str]

    @property
    def n_anchors(self) -> int:
        return len(self.dep_x) - self.n_pairs


def _shrink(item: dict, size: int) -> dict:
    """A PairDataset item (HWC) at the internal size (the resizing inference does at the completer boundary)."""
    h = item["target_rgb"].shape[0]
    if h == size:
        return item
    out = dict(item)
    for k in ("anchor_rgb", "target_rgb", "base_rgb"):
        out[k] = resize(item[k], size)
    for k in ("anchor_alpha", "target_alpha"):
        out[k] = resize(item[k], size)
    for k in ("anchor_mask", "target_mask", "base_mask"):
        out[k] = resize(item[k].astype(np.float32), size) >= 0.5
    known = item["known_mask"]
    out["warped_rgb"], out["known_mask"] = resize_masked_rgb(item["warped_rgb"], known, size)
    out["warped_depth"], _ = resize_masked(item["warped_depth"], known, size)
    for k, m in (("target_depth", "target_mask"), ("anchor_depth", "anchor_mask")):
        out[k], _ = resize_masked(item[k], item[m], size)
    for k in ("base_depth", "anchor_base_depth"):
        out[k], _ = resize_masked(item[k], item[k] > 0, size)
    return out


def _camera(K: np.ndarray, c2w: np.ndarray, size: tuple[int, int]):
    from gcdata.camera import Camera, Intrinsics

    K = np.asarray(K, np.float64)
    return Camera(Intrinsics(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), size[1], size[0]),
                  np.asarray(c2w, np.float64))


def _with_base(item: dict, anchors: dict, options=None, estimator=None) -> dict:
    """A pair item plus the classical completers' answer for its view (``base_rgb``, ``base_mask``, ``base_depth``)
    and the classical D_0 of its anchor (``anchor_base_depth``): what inference gives the networks. The anchor's
    shape proxy is made once per anchor view. With ``estimator`` (a depth estimator, and ``options`` of proxy_front
    d0), the proxy's front is the anchor's D_0 from it, as at inference."""
    from gcdata.progressive.engine import StepInput
    from gcdata.progressive.splat import SplatResult
    from gcdata.views import View

    from ..completers import Anchor

    hw = item["target_mask"].shape
    key_ = (item["asset"], item["anchor_c2w"].tobytes())
    if key_ not in anchors:
        anchors.clear()  # the pairs of one anchor view are consecutive
        a = item["anchor_alpha"][..., None]
        straight = np.where(a > 0, (item["anchor_rgb"] - (1.0 - a)) / np.maximum(a, 1e-6), 0.0)  # un-composite
        image = np.concatenate([np.clip(straight, 0.0, 1.0), a], axis=-1).astype(np.float32)
        anchors[key_] = Anchor(image, _camera(item["K"], item["anchor_c2w"], hw), seed=0, mask=item["anchor_mask"])
        if estimator is not None:
            anchors[key_].depth = estimator.estimate(anchors[key_])[0]
    anchor = anchors[key_]
    cam = _camera(item["K"], item["target_c2w"], hw)
    known = item["known_mask"]
    warped = SplatResult(np.where(known[..., None], item["warped_rgb"], 0.0).astype(np.float32),
                         np.where(known, item["warped_depth"], 0.0).astype(np.float32), known,
                         known.astype(np.float32))
    step = StepInput(item["step"], View(item["view"], "pair", item["step"], 0.0, 0.0, cam), warped,
                     anchor.rgb, item["R"], item["T"])
    out = dict(item)
    out["base_rgb"], out["base_mask"], out["base_depth"] = classical_base(anchor, step, options)
    out["anchor_base_depth"] = anchor_base(anchor)  # the D_0 role's base: always the inflated front
    return out


def load_samples(pairs: list[Path], split: str | None, size: int, limit: int | None = None,
                 base_front: str = "inflation", d0_weights: str | None = None) -> Samples | None:
    """The pairs of ``split`` (None: all) of every folder, in the networks' layouts with their classical bases
    (``base_front``: see :class:`TrainConfig`); None when there are none."""
    from ..completers.learned import LearnedDepthEstimator
    from ..config import OursOptions

    from gcdata.dataset import PairDataset
    from gcdata.render.variant import setup_backend

    setup_backend()  # the classical bases are Mitsuba ray casts of the anchor's shape proxy
    img_x: list[np.ndarray]
    img_x, pose, img_y, dep_x, dep_y, anc_x, anc_y, assets = [], [], [], [], [], [], [], []
    anchors: dict = {}
    options = OursOptions(proxy_front="d0", learned_weights=d0_weights) if base_front == "d0" else None
    estimator = LearnedDepthEstimator(options) if options is not None else None  # loaded once, for every anchor
    for root in pairs:
        has_splits = (root / "splits.json").is_file()
        if split == "val" and not has_splits:
            continue
        ds = PairDataset(root, task="recon", split=split if has_splits else None)
        seen_anchor = set()
        for i in range(len(ds)):
            if limit is not None and len(img_x) >= limit:
                break
            it = _shrink(_with_base(ds[i], anchors, options, estimator), size)
            dist = float(np.linalg.norm(it["anchor_c2w"][:3, 3]))
            p = pose_channels(it["R"], it["T"], dist)
            x = image_inputs(it["warped_rgb"], it["known_mask"], it["anchor_rgb"], p, it["base_rgb"],
                             it["base_mask"])
            img_x.append(x[:IMAGE_POSE_START])
            pose.append(p)
            img_y.append(np.concatenate([it["target_rgb"].transpose(2, 0, 1), it["target_alpha"][None]]))
            z = reference_depth(it["target_c2w"])
            tm = it["target_mask"]
            dep_x.append(depth_inputs(it["target_rgb"], tm, it["warped_depth"], it["known_mask"], z,
                                      it["base_depth"], it["base_depth"] > 0))
            dep_y.append(np.stack([np.where(tm, it["target_depth"] - z, 0.0), tm]).astype(np.float32))
            if it["asset"] not in seen_anchor:
                seen_anchor.add(it["asset"])
                assets.append(it["asset"])
                za = reference_depth(it["anchor_c2w"])
                am = it["anchor_mask"]
                nothing = np.zeros_like(am)
                anc_x.append(depth_inputs(it["anchor_rgb"], am, np.zeros_like(it["anchor_depth"]), nothing, za,
                                          it["anchor_base_depth"], it["anchor_base_depth"] > 0))
                anc_y.append(np.stack([np.where(am, it["anchor_depth"] - za, 0.0), am]).astype(np.float32))
    if not img_x:
        return None
    f = lambda xs: np.ascontiguousarray(np.stack(xs), np.float32)
    return Samples(f(img_x), f(pose), f(img_y), f(dep_x + anc_x), f(dep_y + anc_y), len(img_x), assets)


def cached_samples(out: Path, pairs: list[Path], split: str, size: int, limit: int | None = None,
                   base_front: str = "inflation", d0_weights: str | None = None) -> Samples | None:
    """:func:`load_samples`, kept in ``out/samples_<split>.npz`` for the next start (a resumed run, another seed):
    the classical bases cost a ray cast per pair. The file is used only for the same data, size, bases and format."""
    import io

    from gcdata.imageio import write_bytes_atomic

    base = base_tag(base_front, d0_weights)
    tag = f"{_data_fingerprint(pairs)}/{size}/{limit}/{FORMAT}" + ("" if base == "inflation" else f"/{base}")
    path = out / f"samples_{split}.npz"
    if path.is_file():
        try:
            with np.load(path, allow_pickle=False) as z:
                if str(z["tag"]) == tag:
                    if not int(z["n_pairs"]):
                        return None
                    return Samples(z["img_x"], z["pose"], z["img_y"], z["dep_x"], z["dep_y"],
                                   int(z["n_pairs"]), [str(a) for a in z["assets"]])
        except (OSError, ValueError, KeyError):
            pass  # a damaged cache is remade
    data = load_samples(pairs, split, size, limit, base_front, d0_weights)
    buf = io.BytesIO()
    if data is None:
        np.savez(buf, tag=tag, n_pairs=0)
    else:
        np.savez(buf, tag=tag, img_x=data.img_x, pose=data.pose, img_y=data.img_y, dep_x=data.dep_x,
                 dep_y=data.dep_y, n_pairs=data.n_pairs, assets=np.array(data.assets, dtype=str))
    write_bytes_atomic(path, buf.getvalue())
    return data


def _check_pairs(pairs: list[Path]) -> None:
    from gcdata.layout.pairs import PairsDir

    for root in pairs:
        index = PairsDir(root).index_path
        if not Path(root).is_dir():
            raise TrainingError(f"{root}: no such folder (a `gcdata simulate` output folder)")
        if not index.is_file():
            raise TrainingError(f"{root}: no pairs here ({index.name} not found; make pairs with `gcdata simulate`)")


def _data_fingerprint(pairs: list[Path]) -> str:
    from gcdata.layout.pairs import PairsDir

    h = hashlib.sha256()
    for root in pairs:
        h.update(PairsDir(root).index_path.read_bytes())
        sp = Path(root) / "splits.json"
        h.update(sp.read_bytes() if sp.is_file() else b"-")
    return h.hexdigest()[:16]


# -- the loop ------------------------------------------------------------------------------------------------------
class _Trainer:
    def __init__(self, cfg: TrainConfig, data: Samples, val: Samples | None):
        torch = self.torch = require_torch()
        from .nets import DepthNet, ImageNet

        if cfg.device == "cuda" and not torch.cuda.is_available():
            raise TrainingError("device cuda: torch sees no CUDA GPU here (use --device cpu)")
        torch.set_num_threads(cfg.threads)
        torch.use_deterministic_algorithms(True)
        torch.manual_seed(cfg.seed)
        self.cfg, self.data, self.val = cfg, data, val
        self.dev = torch.device(cfg.device)
        builders = {"f_img": ImageNet, "f_depth": DepthNet}
        self.models = {m: builders[m](tuple(cfg.widths)).to(self.dev) for m in MODEL_NAMES if m in cfg.models}
        self.opts = {m: torch.optim.Adam(net.parameters(), lr=cfg.lr) for m, net in self.models.items()}
        self.lpips = None
        if "f_img" in self.models and cfg.lpips_weight > 0:
            from .lpips_torch import TorchLPIPS

            self.lpips = TorchLPIPS().to(self.dev)
        self.step = 0
        self.history: dict[str, Any] = {"train": [], "val": []}

    # checkpoint ---------------------------------------------------------------------------------------------------
    def state(self, settings: dict) -> dict:
        return {"step": self.step, "settings": settings, "history": self.history,
                "models": {m: n.state_dict() for m, n in self.models.items()},
                "opts": {m: o.state_dict() for m, o in self.opts.items()}}

    def load(self, st: dict) -> None:
        self.step = int(st["step"])
        self.history = st["history"]
        for m, n in self.models.items():
            n.load_state_dict(st["models"][m])
            self.opts[m].load_state_dict(st["opts"][m])

    # batches ------------------------------------------------------------------------------------------------------
    def _t(self, a):
        return self.torch.from_numpy(np.ascontiguousarray(a)).to(self.dev)

    def image_batch(self, d: Samples, idx: np.ndarray):
        s = d.img_x.shape[-1]
        pose = np.broadcast_to(d.pose[idx][:, :, None, None], (len(idx), 12, s, s))
        return self._t(np.concatenate([d.img_x[idx], pose], axis=1)), self._t(d.img_y[idx])  # pose channels last

    def depth_batch(self, d: Samples, idx: np.ndarray, flip: np.ndarray | None = None):
        x, y = d.dep_x[idx], d.dep_y[idx]
        if flip is not None and flip.any():
            x, y = x.copy(), y.copy()
            x[flip], y[flip] = x[flip][..., ::-1], y[flip][..., ::-1]
        return self._t(x), self._t(y)

    def draw(self, model_index: int, step: int):
        cfg, d = self.cfg, self.data
        rng = np.random.default_rng([cfg.seed, step, model_index])
        if model_index == 0:
            return rng.integers(0, d.n_pairs, cfg.batch_size), None
        anchor = rng.random(cfg.batch_size) < cfg.anchor_fraction if d.n_anchors else np.zeros(cfg.batch_size, bool)
        idx = np.where(anchor, d.n_pairs + rng.integers(0, max(d.n_anchors, 1), cfg.batch_size),
                       rng.integers(0, d.n_pairs, cfg.batch_size))
        return idx, rng.random(cfg.batch_size) < 0.5

    # losses -------------------------------------------------------------------------------------------------------
    def image_losses(self, x, y) -> dict:
        F = self.torch.nn.functional
        rgb, logit = compose_image(x, self.models["f_img"](x))
        l1 = (rgb - y[:, :3]).abs().mean()
        bce = F.binary_cross_entropy_with_logits(logit, y[:, 3])
        terms = {"l1": l1, "silhouette_bce": bce}
        total = l1 + self.cfg.silhouette_weight * bce
        if self.lpips is not None:
            lp = self.lpips(rgb.clamp(0.0, 1.0), y[:, :3]).mean()
            terms["lpips"] = lp
            total = total + self.cfg.lpips_weight * lp
        terms["total"] = total
        return terms

    def depth_losses(self, x, y) -> dict:
        pred = compose_depth(x, self.models["f_depth"](x))
        m = y[:, 1]
        l1 = ((pred - y[:, 0]).abs() * m).sum() / m.sum().clamp(min=1.0)
        return {"masked_l1": l1, "total": l1}

    def lr_at(self, step: int) -> float:
        cfg = self.cfg
        if step < cfg.warmup_steps:
            return cfg.lr * (step + 1) / cfg.warmup_steps
        t = (step - cfg.warmup_steps) / max(1, cfg.steps - cfg.warmup_steps)
        return cfg.lr * 0.5 * (1.0 + math.cos(math.pi * min(t, 1.0)))

    def train_step(self) -> dict:
        rec: dict[str, Any] = {"step": self.step + 1}
        for mi, m in enumerate(MODEL_NAMES):
            if m not in self.models:
                continue
            self.models[m].train()
            idx, flip = self.draw(mi, self.step)
            opt = self.opts[m]
            for g in opt.param_groups:
                g["lr"] = self.lr_at(self.step)
            terms = self.image_losses(*self.image_batch(self.data, idx)) if m == "f_img" else \
                self.depth_losses(*self.depth_batch(self.data, idx, flip))
            opt.zero_grad(set_to_none=True)
            terms["total"].backward()
            opt.step()
            rec[m] = {k: round(float(v.detach()), 6) for k, v in terms.items()}
        self.step += 1
        return rec

    def losses_on(self, v: Samples, limit: int | None = None) -> dict:
        """Mean losses of the current networks over a split (f_img: every term; f_depth: masked L1 over the pairs
        and over the anchor views apart). At step 0 these are the classical base's losses."""
        torch = self.torch
        n = v.n_pairs if limit is None else min(limit, v.n_pairs)
        rec = {}
        with torch.no_grad():
            for m, net in self.models.items():
                net.eval()
                if m == "f_img":
                    sums: dict[str, float] = {}
                    for i in range(0, n, 8):
                        c = np.arange(i, min(i + 8, n))
                        for k, val in self.image_losses(*self.image_batch(v, c)).items():
                            sums[k] = sums.get(k, 0.0) + float(val) * len(c)
                    rec[m] = {k: round(x / n, 6) for k, x in sums.items()}
                else:
                    out = {}
                    for name, rows in (("pairs", np.arange(n)), ("anchors", v.n_pairs + np.arange(v.n_anchors))):
                        if len(rows) == 0:
                            continue
                        tot = 0.0
                        for i in range(0, len(rows), 8):
                            c = rows[i:i + 8]
                            tot += float(self.depth_losses(*self.depth_batch(v, c))["masked_l1"]) * len(c)
                        out[f"masked_l1_{name}"] = round(tot / len(rows), 6)
                    rec[m] = out
        return rec

    def validate(self) -> dict:
        return {"step": self.step, **(self.losses_on(self.val) if self.val is not None else {})}


def _save_checkpoint(path: Path, state: dict) -> None:
    from gcdata.imageio import atomic_path

    torch = require_torch()
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def _load_checkpoint(path: Path) -> dict:
    torch = require_torch()
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # torch raises pickle/zip/runtime errors for a damaged file
        raise TrainingError(f"{path}: not a readable checkpoint ({' '.join(str(e).split())[:160]}); "
                            f"--force starts over") from None


def loss_curve(history: dict, path: Path) -> None:
    """The training losses (running mean over 25 steps) and the validation points, one panel per network."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gcdata.imageio import atomic_path

    names = [m for m in MODEL_NAMES if any(m in r for r in history["train"])]
    fig, axes = plt.subplots(1, max(1, len(names)), figsize=(5 * max(1, len(names)), 3.4), dpi=100, squeeze=False)
    for ax, m in zip(axes[0], names):
        rows = [r for r in history["train"] if m in r]
        steps = np.array([r["step"] for r in rows])
        tot = np.array([r[m]["total"] for r in rows])
        k = min(25, len(tot))
        smooth = np.convolve(tot, np.ones(k) / k, mode="valid")
        ax.plot(steps, tot, color="0.8", lw=0.6, label="train (per step)")
        ax.plot(steps[k - 1:], smooth, color="C0", lw=1.5, label=f"train (mean of {k})")
        vrows = [r for r in history["val"] if m in r]
        if vrows:
            key_ = "total" if m == "f_img" else "masked_l1_pairs"
            ax.plot([r["step"] for r in vrows], [r[m].get(key_, np.nan) for r in vrows], "o-", color="C3",
                    label=f"val ({key_})")
        ax.set_title(m)
        ax.set_xlabel("step")
        ax.set_yscale("log")
        ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def export_onnx(model, kind: str, size: int, path: Path, extra: dict | None = None) -> Path:
    """The network as ONNX (batch axis dynamic), with format, kind, input size and channel layout in its metadata."""
    import io

    import onnx

    from gcdata.imageio import write_bytes_atomic

    torch = require_torch()
    inputs, outputs = LAYOUTS[kind]
    model = model.cpu().eval()
    buf = io.BytesIO()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(model, (torch.zeros(1, len(inputs), size, size),), buf, input_names=["x"],
                          output_names=["y"], dynamic_axes={"x": {0: "n"}, "y": {0: "n"}}, opset_version=17,
                          dynamo=False)
    proto = onnx.load_from_string(buf.getvalue())
    meta = {"format": FORMAT, "kind": kind, "input_size": str(size), "inputs": json.dumps(list(inputs)),
            "outputs": json.dumps(list(outputs)), **{k: json.dumps(v) for k, v in (extra or {}).items()}}
    del proto.metadata_props[:]
    for k in sorted(meta):
        p = proto.metadata_props.add()
        p.key, p.value = k, meta[k]
    write_bytes_atomic(path, proto.SerializeToString())
    return path


def mean_onnx(paths: list[Path], path: Path, extra: dict | None = None) -> Path:
    """One ONNX network whose output is the mean of ``paths``' outputs (an ensemble of networks of one kind, size
    and layout; each graph's names prefixed, all fed the one input). The first network's metadata, plus
    ``ensemble`` (the members' sha256) and ``extra``. onnx's compose module merges graphs only by wiring one's
    outputs to another's inputs, so the parallel graphs and the mean are put together here."""
    import hashlib

    import onnx
    from onnx import compose, helper

    from gcdata.imageio import write_bytes_atomic

    if len(paths) < 2:
        raise ValueError("an ensemble of at least two networks")
    models = [onnx.load(str(p)) for p in paths]
    first = models[0]
    meta = {p.key: p.value for p in first.metadata_props}
    for p, m in zip(paths, models):
        other = {q.key: q.value for q in m.metadata_props}
        if any(other.get(k) != meta.get(k) for k in ("format", "kind", "input_size", "inputs", "outputs")):
            raise ValueError(f"{p}: another kind, size or layout than {paths[0]}")
    x, y = first.graph.input[0], first.graph.output[0]
    nodes, inits, outs = [], [], []
    for i, m in enumerate(models):
        g = compose.add_prefix(m, f"m{i}_").graph
        for n in g.node:  # the member's input is the shared one
            n.input[:] = [x.name if v == g.input[0].name else v for v in n.input]
        nodes += list(g.node)
        inits += list(g.initializer)
        outs.append(g.output[0].name)
    inits.append(helper.make_tensor("mean_scale", onnx.TensorProto.FLOAT, [], [1.0 / len(models)]))
    nodes += [helper.make_node("Sum", outs, ["mean_sum"]), helper.make_node("Mul", ["mean_sum", "mean_scale"], [y.name])]
    model = helper.make_model(helper.make_graph(nodes, "mean", [x], [y], inits), opset_imports=first.opset_import)
    model.ir_version = first.ir_version
    meta["ensemble"] = json.dumps([hashlib.sha256(Path(p).read_bytes()).hexdigest() for p in paths])
    meta.update({k: json.dumps(v) for k, v in (extra or {}).items()})
    for k in sorted(meta):
        q = model.metadata_props.add()
        q.key, q.value = k, meta[k]
    onnx.checker.check_model(model)
    write_bytes_atomic(path, model.SerializeToString())
    return path


def machine() -> dict:
    torch = require_torch()
    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(), "python": platform.python_version(), "torch": torch.__version__,
            "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None}


def train_completers(pairs: list[str | Path], cfg: TrainConfig, log: Callable[[str], None] = print,
                     on_step: Callable[[int], None] | None = None) -> dict:
    """Train (or resume, or only export a finished run) and export; returns the run's ``training.json`` document.
    ``on_step(step)`` is called after every step (tests interrupt a run with it)."""
    from gcdata.layout import write_json

    dirs = [Path(p) for p in pairs]
    if not dirs:
        raise TrainingError("give at least one PAIRS folder (a `gcdata simulate` output)")
    _check_pairs(dirs)
    base = base_tag(cfg.base_front, cfg.d0_weights)  # a missing D_0 network named before anything is written
    if cfg.base_front == "d0":  # and an unreadable one (loaded once: the bases' estimator finds it loaded)
        from ..completers.learned import load_model

        load_model("d_0", cfg.d0_weights)
    out = Path(cfg.out)
    t_load = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    bases = (cfg.base_front, cfg.d0_weights)
    data = cached_samples(out, dirs, "train", cfg.input_size, None, *bases)
    if data is None:
        raise TrainingError(f"{', '.join(map(str, dirs))}: no reconstruction pairs in the train split")
    val = cached_samples(out, dirs, "val", cfg.input_size, cfg.max_val_pairs, *bases)
    log(f"data: {data.n_pairs} train pairs ({len(data.assets)} assets, {data.n_anchors} anchor views), "
        f"{val.n_pairs if val else 0} val pairs, at {cfg.input_size} px ({time.perf_counter() - t_load:.1f} s)")
    settings = {**cfg.settings(), "data": _data_fingerprint(dirs)}
    tr = _Trainer(cfg, data, val)
    ckpt = out / "checkpoint.pt"
    if ckpt.is_file() and not cfg.force:
        st = _load_checkpoint(ckpt)
        if st.get("settings") != settings:
            raise TrainingError(f"{ckpt}: a checkpoint of other settings or data (--force starts over)")
        tr.load(st)
        log(f"resumed from {ckpt} at step {tr.step}")
    from .nets import parameter_count

    log("parameters: " + ", ".join(f"{m} {parameter_count(n):,}" for m, n in tr.models.items()))
    if tr.step == 0 and val is not None and cfg.val_every:
        v = tr.validate()
        tr.history["val"].append(v)
        log("val at step 0 (the classical base): " + "; ".join(
            f"{m} " + ", ".join(f"{k} {x:.4f}" for k, x in v[m].items()) for m in MODEL_NAMES if m in v))
    t0 = time.perf_counter()
    elapsed0 = tr.history.get("train_s", 0.0)
    start = tr.step
    while tr.step < cfg.steps:
        rec = tr.train_step()
        tr.history["train"].append(rec)
        s = tr.step
        if s % cfg.log_every == 0 or s == cfg.steps:
            dt = time.perf_counter() - t0
            losses = "  ".join(f"{m} {rec[m]['total']:.4f}" for m in MODEL_NAMES if m in rec)
            log(f"step {s}/{cfg.steps}  {losses}  lr {tr.lr_at(s - 1):.2e}  {dt:.0f} s "
                f"({dt / max(1, s - start):.2f} s/step)")
        if (cfg.val_every and s % cfg.val_every == 0) or s == cfg.steps:
            v = tr.validate()
            if len(v) > 1:
                tr.history["val"].append(v)
                log(f"val at step {s}: " + "; ".join(f"{m} " + ", ".join(f"{k} {x:.4f}" for k, x in v[m].items())
                                                    for m in MODEL_NAMES if m in v))
        if s % cfg.checkpoint_every == 0 or s == cfg.steps:
            tr.history["train_s"] = elapsed0 + time.perf_counter() - t0
            _save_checkpoint(ckpt, tr.state(settings))
        if on_step is not None:
            on_step(s)
    write_json(out / "history.json", tr.history)
    loss_curve(tr.history, out / "loss_curve.png")
    final_val = tr.history["val"][-1] if tr.history["val"] else None
    doc = {"config": to_dict(cfg), "pairs": [str(p) for p in dirs], "data_fingerprint": settings["data"],
           "base": base,
           "train_pairs": data.n_pairs, "train_assets": len(data.assets), "anchor_views": data.n_anchors,
           "val_pairs": val.n_pairs if val else 0, "steps": cfg.steps, "seed": cfg.seed,
           "train_s": round(tr.history.get("train_s", 0.0), 1), "machine": machine(),
           "parameters": {m: parameter_count(n) for m, n in tr.models.items()}, "validation": final_val,
           "validation_classical": next((r for r in tr.history["val"] if r["step"] == 0), None),
           "final_train": tr.history["train"][-1] if tr.history["train"] else None, "format": FORMAT}
    for m, net in tr.models.items():
        export_onnx(net, m, cfg.input_size, out / "export" / f"{m}.onnx",
                    {"steps": cfg.steps, "seed": cfg.seed, "data_fingerprint": settings["data"],
                     "validation": (final_val or {}).get(m)})
    write_json(out / "export" / "training.json", doc)
    log(f"-> {out / 'export'} ({', '.join(f'{m}.onnx' for m in tr.models)}), {out / 'loss_curve.png'}")
    return doc


__all__ = ["TrainConfig", "train_completers", "export_onnx", "load_samples", "GcdataError"]
