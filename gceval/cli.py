"""``gceval`` command line: thin front-end over :mod:`gceval.metrics` (and the evaluation protocol), declared with
the same :class:`gcdata.clitools.CommandLine` as ``gcdata``."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from gcdata.clitools import CommandLine
from gcdata.errors import GcdataError

cli = CommandLine("gceval", "GarmentCrafter evaluation toolkit")


class CLIError(GcdataError):
    """A user-facing error of a gceval command: printed as one line, exit status 2."""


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


def _image_metrics_args(p) -> None:
    p.add_argument("a", help="predicted image (PNG/JPEG, or .npy float (H,W,3) in [0,1])")
    p.add_argument("b", help="reference image")
    p.add_argument("--mask", help="PNG mask (white = evaluated; alpha channel if RGBA)")
    p.add_argument("--background", choices=["white", "black"], default="white",
                   help="colour transparent pixels are composited over (default white)")
    p.add_argument("--json", action="store_true", help="print a JSON object")


@cli.command("image-metrics", "PSNR, SSIM and LPIPS of two images (PNG, or .npy float (H,W,3) in [0,1])",
             arguments=_image_metrics_args)
def cmd_image_metrics(args, cfg) -> int:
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
    prediction, a point cloud (N,3) (PLY without faces, NPY, XYZ) -- both through :mod:`gcdata.exchange`."""
    from gcdata.errors import AssetError, PointCloudWithoutFaces
    from gcdata.exchange import SUPPORTED_SUFFIXES, load_asset, load_point_cloud

    p = Path(path)
    if p.suffix.lower() in SUPPORTED_SUFFIXES:
        try:
            v, f, _ = load_asset(p).merged()
            return v, f
        except PointCloudWithoutFaces:
            if need_mesh:
                raise CLIError(f"{p}: the ground truth must be a mesh with faces, got a point cloud") from None
    elif need_mesh:
        raise AssetError(f"{p}: the ground truth must be a mesh ({', '.join(SUPPORTED_SUFFIXES)})")
    return load_point_cloud(p)


def _chamfer_args(p) -> None:
    p.add_argument("pred", help="predicted point cloud (PLY/XYZ/NPY) or mesh (OBJ/PLY/GLB)")
    p.add_argument("gt", help="ground-truth mesh")
    p.add_argument("--samples", type=int, default=100_000, help="surface samples (default 100000)")
    p.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    p.add_argument("--threshold", type=float, default=0.01, help="F-score threshold (default 0.01)")
    p.add_argument("--json", action="store_true", help="print a JSON object")


@cli.command("chamfer", "point-to-mesh Chamfer distance and F-score of a prediction against a GT mesh",
             arguments=_chamfer_args)
def cmd_chamfer(args, cfg) -> int:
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


# -- run / methods / config --------------------------------------------------------------------------------------
from gceval.config import EvalConfig  # noqa: E402  (light: dataclasses only)

CONFIGS = {"eval": EvalConfig}


@cli.command("run", "evaluate a method under the protocol: RESULTS/NAME/summary.json and per-asset results",
             config=EvalConfig, progress=True)
def cmd_run(args, cfg: EvalConfig) -> int:
    from gceval.run import run_eval

    summary, doc = run_eval(cfg, show_progress=not args.quiet)
    print(summary.text())
    f = lambda x, p=3: "-" if x is None else f"{x:.{p}f}"
    r, n = doc["reconstruction"], doc["nvs"]
    print(f"{doc['method']['name']} over {doc['counts']['complete']} assets: reconstruction LPIPS {f(r['lpips'])} "
          f"PSNR {f(r['psnr'], 2)} SSIM {f(r['ssim'])} Chamfer {f(r['chamfer'], 4)} F-score {f(r['fscore'])}; "
          f"NVS LPIPS {f(n['lpips'])} PSNR {f(n['psnr'], 2)} SSIM {f(n['ssim'])} CVCS {f(n['cvcs'], 4)}"
          + ("  [saw the ground truth: an upper bound]" if doc["method"]["uses_ground_truth"] else ""))
    print(f"-> {summary.out_dir / 'summary.json'}")
    return 0 if summary.ok else 1


@cli.command("methods", "list the methods and completers that can be named, a line each")
def cmd_methods(args, cfg) -> int:
    from gceval.completers import DEPTH_COMPLETERS, DEPTH_ESTIMATORS, IMAGE_COMPLETERS
    from gceval.methods import METHODS

    for reg in (METHODS, IMAGE_COMPLETERS, DEPTH_COMPLETERS, DEPTH_ESTIMATORS):
        for name, e in reg.entries().items():
            print(f"{reg.kind + ':':17s} {name:14s} {reg.describe(name)}  [{e.origin}: {e.spec}]")
    return 0


@cli.command("config", "print the packaged default config (eval) to copy and edit",
             arguments=lambda p: p.add_argument("name", choices=sorted(CONFIGS)))
def cmd_config(args, cfg) -> int:
    from gcdata.clitools import print_config

    return print_config(CONFIGS, args.name)


def main(argv=None) -> int:
    return cli.main(argv)


if __name__ == "__main__":
    sys.exit(main())
