"""``gceval`` command line: thin argparse front-end over :mod:`gceval.metrics`.

Subcommands register themselves with :func:`subcommand`; ``run`` and ``report`` can be added the same way."""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

_COMMANDS: dict = {}


class CLIError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def subcommand(name: str, help: str):
    """Register ``setup(parser)`` + ``run(args) -> int`` as ``gceval NAME``: decorate a class with both as statics."""
    def deco(cls):
        _COMMANDS[name] = (help, cls)
        return cls
    return deco


def _jsonable(x):
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)  # 'inf' (identical images): JSON has no infinity
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


# -- image-metrics ---------------------------------------------------------------------------------------------
def _read_image(path: str, background) -> np.ndarray:
    from gcdata.imageio import read_rgb_float

    p = Path(path)
    if p.suffix.lower() == ".npy":
        try:
            a = np.load(p, allow_pickle=False)
        except (OSError, ValueError) as e:
            raise CLIError(f"{p}: not a readable .npy array ({e})") from None
        return a
    return read_rgb_float(p, background=background)


def _read_mask(path: str) -> np.ndarray:
    from gcdata.imageio import read_png

    m = read_png(path)
    if m.ndim == 3:
        m = m[..., 3] if m.shape[2] == 4 else m.mean(axis=2)
    return m.astype(np.float64) / 255.0 > 0.5


@subcommand("image-metrics", "PSNR, SSIM and LPIPS of two images (PNG, or .npy float (H,W,3) in [0,1])")
class ImageMetrics:
    @staticmethod
    def setup(p):
        p.add_argument("a", help="predicted image")
        p.add_argument("b", help="reference image")
        p.add_argument("--mask", help="PNG mask (white = evaluated; alpha channel if RGBA)")
        p.add_argument("--background", choices=["white", "black"], default="white",
                       help="colour transparent pixels are composited over (default white)")
        p.add_argument("--json", action="store_true", help="print a JSON object")

    @staticmethod
    def run(args) -> int:
        from gceval.metrics import BACKGROUNDS, image_metrics

        bg = BACKGROUNDS[args.background]
        a = _read_image(args.a, bg)
        b = _read_image(args.b, bg)
        mask = _read_mask(args.mask) if args.mask else None
        try:
            res = image_metrics(a, b, mask=mask, background=args.background, names=(args.a, args.b))
        except ValueError as e:
            msg = str(e)
            if msg.startswith("mask:") and args.mask:
                msg = f"{args.mask}: {msg[len('mask: '):]}"
            raise CLIError(msg) from None
        res["files"] = {"a": args.a, "b": args.b, "mask": args.mask}
        if args.json:
            print(json.dumps(_jsonable(res), indent=2))
        else:
            print(f"PSNR  {res['psnr']:.4f} dB\nSSIM  {res['ssim']:.6f}\nLPIPS {res['lpips']:.6f}")
        return 0


# -- chamfer ---------------------------------------------------------------------------------------------------
def _load_geometry(path: str, need_mesh: bool):
    """A (vertices, faces) tuple from any mesh the toolkit's asset loader reads (OBJ/GLB/PLY/USD...), or, for the
    prediction, a point cloud (N,3) (PLY without faces, NPY, XYZ) -- both through :mod:`gcdata.assets`."""
    from gcdata.assets import SUPPORTED_SUFFIXES, AssetError, load_asset, load_point_cloud

    p = Path(path)
    try:
        if p.suffix.lower() in SUPPORTED_SUFFIXES:
            try:
                v, f, _ = load_asset(p).merged()
                return v, f
            except AssetError as e:
                if need_mesh or "point cloud without faces" not in str(e):
                    raise
        elif need_mesh:
            raise AssetError(f"{p}: the ground truth must be a mesh ({', '.join(SUPPORTED_SUFFIXES)})")
        return load_point_cloud(p)
    except AssetError as e:
        msg = str(e)
        if need_mesh and "point cloud without faces" in msg:
            msg = f"{p}: the ground truth must be a mesh with faces, got a point cloud"
        raise CLIError(msg) from None


@subcommand("chamfer", "point-to-mesh Chamfer distance and F-score of a prediction against a GT mesh")
class Chamfer:
    @staticmethod
    def setup(p):
        p.add_argument("pred", help="predicted point cloud (PLY/XYZ/NPY) or mesh (OBJ/PLY/GLB)")
        p.add_argument("gt", help="ground-truth mesh")
        p.add_argument("--samples", type=int, default=100_000, help="surface samples (default 100000)")
        p.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
        p.add_argument("--threshold", type=float, default=0.01, help="F-score threshold (default 0.01)")
        p.add_argument("--json", action="store_true", help="print a JSON object")

    @staticmethod
    def run(args) -> int:
        from gceval.metrics import chamfer

        if args.samples <= 0:
            raise CLIError(f"--samples must be positive, got {args.samples}")
        if not (math.isfinite(args.threshold) and args.threshold > 0):
            raise CLIError(f"--threshold must be a positive number, got {args.threshold}")
        pred = _load_geometry(args.pred, need_mesh=False)
        gt = _load_geometry(args.gt, need_mesh=True)
        try:
            res = chamfer(pred, gt, samples=args.samples, rng=np.random.default_rng(args.seed),
                          threshold=args.threshold)
        except ValueError as e:
            raise CLIError(f"{args.pred} vs {args.gt}: {e}") from None
        res["seed"] = args.seed
        res["files"] = {"pred": args.pred, "gt": args.gt}
        if args.json:
            print(json.dumps(_jsonable(res), indent=2))
        else:
            print(f"Chamfer     {res['chamfer']:.6f}\npred->gt    {res['pred_to_gt']:.6f}\n"
                  f"gt->pred    {res['gt_to_pred']:.6f}\nF@{res['threshold']:g}     {res['fscore']:.4f}")
        return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gceval", description="GarmentCrafter evaluation toolkit")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (help_, cls) in _COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_)
        cls.setup(p)
        p.set_defaults(_run=cls.run)
    return parser


def main(argv=None) -> int:
    from gcdata.imageio import ImageReadError
    from gceval.metrics.lpips import LPIPSWeightsError

    args = build_parser().parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except (CLIError, ImageReadError, LPIPSWeightsError) as e:
        print(f"gceval {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
