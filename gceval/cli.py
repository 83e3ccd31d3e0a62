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
        return None  # PSNR inf (identical images): JSON has no infinity; null, as in summary.json
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


# -- image-metrics ---------------------------------------------------------------------------------------------
def _image_metrics_args(p) -> None:
    p.add_argument("a", help="predicted image (PNG/JPEG, or .npy float (H,W,3) in [0,1]), or a folder of them")
    p.add_argument("b", help="reference image, or a folder of images named as in A (same relative paths)")
    p.add_argument("--mask", help="PNG mask (white = evaluated; alpha channel if RGBA); with folders: one mask for "
                                  "all, or a folder of same-named PNG masks")
    p.add_argument("--background", choices=["white", "black"], default="white",
                   help="colour transparent pixels are composited over (default white)")
    p.add_argument("--json", action="store_true", help="print a JSON object (PSNR of identical images: null)")


@cli.command("image-metrics", "PSNR, SSIM and LPIPS of two images (PNG, or .npy float (H,W,3) in [0,1]), or of "
             "two folders of same-named images (a line each and the mean)", arguments=_image_metrics_args)
def cmd_image_metrics(args, cfg) -> int:
    from gceval.metrics import image_metrics

    if Path(args.a).is_dir() or Path(args.b).is_dir():
        return _image_metrics_folders(args)
    try:
        res = image_metrics(args.a, args.b, mask=args.mask, background=args.background)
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


def _image_metrics_folders(args) -> int:
    from gceval.metrics import image_metrics_folders

    for d in (args.a, args.b):
        if not Path(d).is_dir():
            raise CLIError(f"{d}: not a folder (give two images or two folders)")
    res = image_metrics_folders(args.a, args.b, mask=args.mask, background=args.background)
    if args.json:
        print(json.dumps(_jsonable(res), indent=2))
    else:
        rows = [*res["images"].items()] + ([(f"mean of {res['count']}", res["mean"])] if res["count"] else [])
        width = max(len(name) for name, _ in rows) if rows else 0
        for name, r in rows:
            print(f"{name:<{width}}  PSNR {r['psnr']:8.4f} dB  SSIM {r['ssim']:.6f}  LPIPS {r['lpips']:.6f}")
    for name, why in res["failed"].items():
        print(f"FAILED {name}: {why}", file=sys.stderr)
    for side, folder, names in (("b", args.b, res["missing_in_b"]), ("a", args.a, res["missing_in_a"])):
        for name in names:
            print(f"missing: {Path(folder) / name} (no counterpart of "
                  f"{Path(args.a if side == 'b' else args.b) / name})", file=sys.stderr)
    return 0 if not (res["failed"] or res["missing_in_a"] or res["missing_in_b"]) else 1


# -- chamfer ---------------------------------------------------------------------------------------------------
def _chamfer_args(p) -> None:
    p.add_argument("pred", help="predicted point cloud (PLY/XYZ/NPY) or mesh (OBJ/PLY/GLB), or a `gceval run` / "
                                "pairs asset folder")
    p.add_argument("gt", help="ground-truth mesh file, or a rendered asset folder (its mesh.glb: the normalised "
                              "frame of the toolkit's outputs)")
    p.add_argument("--samples", type=int, default=100_000, help="surface samples (default 100000)")
    p.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    p.add_argument("--threshold", type=float, default=0.01, help="F-score threshold (default 0.01)")
    p.add_argument("--json", action="store_true", help="print a JSON object")


@cli.command("chamfer", "point-to-mesh Chamfer distance and F-score of a prediction against a GT mesh",
             arguments=_chamfer_args)
def cmd_chamfer(args, cfg) -> int:
    from gceval.metrics import FrameMismatch, chamfer

    if args.samples <= 0:
        raise CLIError(f"--samples must be positive, got {args.samples}")
    if not (math.isfinite(args.threshold) and args.threshold > 0):
        raise CLIError(f"--threshold must be a positive number, got {args.threshold}")
    try:
        res = chamfer(args.pred, args.gt, samples=args.samples, rng=np.random.default_rng(args.seed),
                      threshold=args.threshold)
    except FrameMismatch as e:
        raise CLIError(str(e)) from None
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

CONFIGS = cli.configs  # `gceval config NAME`: eval, train (below)
CONFIGS["eval"] = EvalConfig


def _method_options_help(argv: list[str]) -> str | None:
    """`gceval run --method NAME --help`: the sections of the options above that NAME reads (its
    ``option_sections``: their flags), and the options it declares of its own (its Options dataclass), if any."""
    import dataclasses
    import textwrap

    from gcdata.config import config_flags

    name = next((argv[i + 1] for i, a in enumerate(argv[:-1]) if a == "--method"), None)
    name = name or next((a.partition("=")[2] for a in argv if a.startswith("--method=")), None)
    if not name:
        return "The chosen method's own options: `gceval run --method NAME --help`."
    from gceval.methods import METHODS

    try:
        method = METHODS.load(name)
    except Exception as e:  # help prints whatever the spec is; running it names the error
        return f"method {name!r}: cannot be loaded ({e})"
    lines = []
    sections = getattr(method, "option_sections", ())
    if sections:
        flags = {dotted: flag for flag, dotted, _, _ in config_flags(EvalConfig)}
        lines.append(f"method {name!r} reads these options of the run:")
        for s in sections:
            names = [flag for f in dataclasses.fields(s) for dotted, flag in flags.items()
                     if dotted == f"options.{f.name}" or dotted.startswith(f"options.{f.name}.")]
            doc = " ".join((s.__doc__ or s.__name__).replace(":mod:", "").replace("`", "").split())
            lines.append(textwrap.fill(f"{s.__name__}: {doc} {', '.join(names)}", width=100, initial_indent="  ",
                                       subsequent_indent="      ", break_on_hyphens=False))
    cls = getattr(method, "Options", None)
    if cls is None:
        lines.append(f"method {name!r} declares no options of its own (--method-option)."
                     if sections else f"method {name!r} declares no options of its own: the options above apply.")
        return "\n".join(lines)
    lines.append(f"options of method {name!r} (--method-option KEY=VALUE ...):")
    defaults = cls()
    for f in dataclasses.fields(cls):
        help_ = " ".join(str(f.metadata.get("help", "")).split())
        lines.append(textwrap.fill(f"{f.name} (default {getattr(defaults, f.name)!r}): {help_}", width=100,
                                   initial_indent="  ", subsequent_indent="      "))
    return "\n".join(lines)


@cli.command("run", "evaluate a method under the protocol: RESULTS/NAME/summary.json and per-asset results",
             config=EvalConfig, progress=True, epilog=_method_options_help)
def cmd_run(args, cfg: EvalConfig) -> int:
    from gceval.run import run_eval

    summary, doc = run_eval(cfg, show_progress=not args.quiet)
    print(summary.text())
    from gceval.metrics.table import format_value, spec

    chosen = doc["protocol"].get("metrics") or {}  # the protocol's metrics per table, as the summary records them
    line = lambda t: " ".join(f"{spec(k).label} {format_value(k, doc[t].get(k))}" for k in chosen.get(t, []))
    print(f"{doc['method']['name']} over {doc['counts']['complete']} assets: reconstruction {line('reconstruction')}; "
          f"NVS {line('nvs')}" + ("  [saw the ground truth: an upper bound]" if doc["method"]["uses_ground_truth"]
                                  else ""))
    print(f"-> {summary.out_dir / 'summary.json'}")
    return 0 if summary.ok else 1


from gceval.config import LeaderboardConfig  # noqa: E402


def _leaderboard_args(p) -> None:
    p.add_argument("results", nargs="+", type=Path, help="`gceval run` results folders (RESULTS, or RESULTS/NAME)")


@cli.command("leaderboard", "benchmark report of any number of runs: Markdown, HTML, LaTeX, CSV, JSON and figures",
             config=LeaderboardConfig, arguments=_leaderboard_args)
def cmd_leaderboard(args, cfg: LeaderboardConfig) -> int:
    from gceval.report import build_leaderboard, find_runs, write_reports

    runs = find_runs(args.results)
    board = build_leaderboard(runs, cfg.seed, cfg.bootstrap)
    paths = write_reports(board, runs, cfg.out, cfg.ground_truth, views=cfg.views, ci=cfg.latex_ci,
                          viewer_asset=cfg.viewer_asset, workers=cfg.workers, show_progress=True)
    rec = board["tables"]["reconstruction"]
    print(f"{len(runs)} runs, ranked on {len(board['common_assets'])} common assets"
          + ("" if board["protocols_agree"] else "; WARNING: the runs' protocols differ"))
    for row in rec["rows"]:
        cells = [f"{x['label']} " + ("-" if row["metrics"][x["key"]]["mean"] is None else
                                     f"{row['metrics'][x['key']]['mean']:.{x['decimals']}f}") for x in rec["metrics"]]
        print(f"  {row['rank'] or '-':>2} {row['run']:<28} " + "  ".join(cells)
              + ("  (upper bound)" if row["upper_bound"] else ""))
    for line in board["nonfinite_values"]:
        print(f"  WARNING: non-finite value, not ranked: {line}")
    for kind, path in paths.items():
        print(f"-> {path}")
    return 0


from gceval.benchmark import BenchmarkConfig  # noqa: E402  (dataclass only)


def _benchmark_args(p) -> None:
    p.add_argument("action", choices=["create"], help="create: write the manifest of a folder of garment assets")
    p.add_argument("assets", type=Path, help="the folder of garment files that is the test set")


@cli.command("benchmark", "write a test-set manifest: every file with sha256 and size, licence, protocol, URLs",
             config=BenchmarkConfig, arguments=_benchmark_args)
def cmd_benchmark(args, cfg: BenchmarkConfig) -> int:
    from gceval.benchmark import create_benchmark

    path, doc = create_benchmark(args.assets, cfg)
    print(f"{path}: {cfg.name}: {len(doc['assets'])} assets, {len(doc['files'])} files, "
          f"{sum(e['size'] for e in doc['files'])} bytes")
    return 0


from gceval.train.trainer import TrainConfig  # noqa: E402  (dataclass only: torch is imported when training starts)


def _train_args(p) -> None:
    p.add_argument("pairs", nargs="+", type=Path, help="`gcdata simulate` output folders (their train split trains, "
                                                       "their val split validates)")


@cli.command("train-completers", "train the learned completers f_img and f_depth on gcdata pairs, export ONNX "
             "(needs the train extra: torch)", config=TrainConfig, arguments=_train_args)
def cmd_train_completers(args, cfg: TrainConfig) -> int:
    from gceval.train.trainer import train_completers

    train_completers(args.pairs, cfg, log=lambda line: print(line, flush=True))
    return 0


@cli.command("methods", "list the methods and completers that can be named, a line each")
def cmd_methods(args, cfg) -> int:
    from gceval.completers import DEPTH_COMPLETERS, DEPTH_ESTIMATORS, IMAGE_COMPLETERS
    from gceval.methods import METHODS

    for reg in (METHODS, IMAGE_COMPLETERS, DEPTH_COMPLETERS, DEPTH_ESTIMATORS):
        for name, e in reg.entries().items():
            print(f"{reg.kind + ':':17s} {name:14s} {reg.describe(name)}  [{e.origin}: {e.spec}]")
    return 0


@cli.command("protocols", "list the evaluation protocols; with NAME or FILE.yaml, print that protocol as YAML (a "
             "file of your own starts as a copy of it)",
             arguments=lambda p: p.add_argument("protocol", nargs="?", help="a registered name or a protocol YAML "
                                                                            "file (validated)"))
def cmd_protocols(args, cfg) -> int:
    import yaml

    from gceval.protocol import describe_protocols, get_protocol, to_dict

    if not args.protocol:
        print("\n".join(describe_protocols()))
        return 0
    doc = to_dict(get_protocol(args.protocol))
    print(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100), end="")
    return 0


@cli.command("config", "print the default config (eval, train) as commented YAML, to copy "
                       "and edit",
             arguments=lambda p: p.add_argument("name", choices=sorted(CONFIGS)))
def cmd_config(args, cfg) -> int:
    from gcdata.clitools import print_config

    return print_config(CONFIGS, args.name)


CONFIGS["train"] = TrainConfig


def main(argv=None) -> int:
    return cli.main(argv)


if __name__ == "__main__":
    sys.exit(main())
