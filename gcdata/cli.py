"""`gcdata` command line: thin wrappers that parse flags into config keys and call the library."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .config import ConfigError

COMMANDS = {}


def command(name: str, help: str):
    def deco(fn):
        COMMANDS[name] = (fn, help)
        return fn
    return deco


def _add_render_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("inputs", nargs="+", type=Path, help="asset files or folders, then the output folder")
    p.add_argument("--config", type=Path, default=None, help="YAML config (default: configs/render.yaml)")
    p.add_argument("--resolution", type=int, help="image width and height in pixels (key: resolution)")
    p.add_argument("--spp", type=int, help="samples per pixel of the RGB pass (key: spp)")
    p.add_argument("--seed", type=int, help="global seed (key: seed)")
    p.add_argument("--workers", type=int, help="parallel worker processes (key: workers)")
    p.add_argument("--force", action="store_true", default=None, help="re-render complete assets (key: force)")
    p.add_argument("--trajectories", nargs="+", help="zigzag circular random eval12 eval6 (key: trajectories)")
    p.add_argument("--random-views", type=int, dest="random_views", help="number of random views (key: random_views)")
    p.add_argument("--variant", help="Mitsuba variant or 'auto' (key: variant)")
    p.add_argument("--linear-exr", action="store_true", default=None, dest="write_linear_exr",
                   help="also write linear RGBA EXR (key: write_linear_exr)")
    p.add_argument("--samples", action="store_true", default=None,
                   help="first write the embedded sample garments into the (single) input folder (key: samples)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


@command("render", "render garment assets to ground-truth RGB, depth, mask, normals and cameras")
def cmd_render(args) -> int:
    from .render_job import load_render_config, render_dataset

    if len(args.inputs) < 2:
        print("gcdata render: give at least one input (file or folder) and the output folder", file=sys.stderr)
        return 2
    *inputs, out = args.inputs
    overrides = {k: getattr(args, k) for k in ("resolution", "spp", "seed", "workers", "force", "trajectories",
                                                "random_views", "variant", "write_linear_exr", "samples")}
    cfg = load_render_config(args.config, overrides)
    if cfg.samples:
        from .samples import write_samples

        if len(inputs) != 1:
            print("gcdata render --samples: give exactly one input folder to write the samples into", file=sys.stderr)
            return 2
        written = write_samples(inputs[0], seed=cfg.seed)
        print(f"wrote {len(written)} sample garments to {inputs[0]}", file=sys.stderr)
    summary = render_dataset(inputs, out, cfg, show_progress=not args.quiet)
    print(summary.text())
    return 0 if summary.ok else 1


@command("samples", "write the embedded sample garments (OBJ+MTL+PNG, GLB) into a folder")
def cmd_samples(args) -> int:
    from .samples import write_samples

    written = write_samples(args.out, seed=args.seed)
    for p in written:
        print(p)
    return 0


@command("simulate", "replay progressive inference on rendered ground truth and write training pairs")
def cmd_simulate(args) -> int:
    from .simulate_job import load_simulate_config, simulate_dataset

    overrides = {"task": args.task, "trajectory": args.trajectory, "step_deg": args.step_deg,
                 "random_views": args.random_views, "seed": args.seed, "force": args.force,
                 "report_samples": args.report_samples}
    for name in ("outlier_removal", "open_hole_detection", "clip_far_depth", "cull_backfaces", "free_space_check"):
        v = getattr(args, name)
        if v is not None:
            overrides[f"progressive.{name}"] = v
    if args.splat_radius_scale is not None:
        overrides["progressive.splat_radius_scale"] = args.splat_radius_scale
    cfg = load_simulate_config(args.config, overrides)
    summary = simulate_dataset(args.render_dir, args.out, cfg, show_progress=not args.quiet)
    print(summary.text())
    return 0 if summary.ok else 1


def _add_simulate_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("render_dir", type=Path, help="output folder of `gcdata render`")
    p.add_argument("out", type=Path, help="output folder for the pairs")
    p.add_argument("--config", type=Path, default=None, help="YAML config (default: configs/simulate.yaml)")
    p.add_argument("--task", choices=["recon"], help="pair type (key: task)")
    p.add_argument("--trajectory", choices=["zigzag", "circular"], help="(key: trajectory)")
    p.add_argument("--step-deg", type=float, dest="step_deg", help="trajectory step in degrees (key: step_deg)")
    p.add_argument("--random-views", type=int, dest="random_views", help="(key: random_views)")
    p.add_argument("--seed", type=int, help="(key: seed)")
    p.add_argument("--force", action="store_true", default=None, help="redo complete assets (key: force)")
    p.add_argument("--report-samples", type=int, dest="report_samples",
                   help="surface samples of the Chamfer/coverage report, 0 = none (key: report_samples)")
    p.add_argument("--splat-radius-scale", type=float, dest="splat_radius_scale",
                   help="(key: progressive.splat_radius_scale)")
    for name in ("outlier_removal", "open_hole_detection", "clip_far_depth", "cull_backfaces", "free_space_check"):
        flag = name.replace("_", "-")
        p.add_argument(f"--{flag}", dest=name, action="store_true", default=None, help=f"(key: progressive.{name})")
        p.add_argument(f"--no-{flag}", dest=name, action="store_false", help=f"(key: progressive.{name})")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


@command("preview", "write a contact sheet (PNG) of every step of one simulated asset")
def cmd_preview(args) -> int:
    from .layout import LayoutError
    from .preview import contact_sheet

    try:
        out = contact_sheet(args.pair_dir, args.out)
    except LayoutError as e:
        print(f"gcdata preview: {e}", file=sys.stderr)
        return 1
    print(out)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gcdata", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("render", help=COMMANDS["render"][1])
    _add_render_args(p)
    p = sub.add_parser("samples", help=COMMANDS["samples"][1])
    p.add_argument("out", type=Path)
    p.add_argument("--seed", type=int, default=0)
    _add_simulate_args(sub.add_parser("simulate", help=COMMANDS["simulate"][1]))
    p = sub.add_parser("preview", help=COMMANDS["preview"][1])
    p.add_argument("pair_dir", type=Path, help="PAIRS/ASSET folder written by `gcdata simulate`")
    p.add_argument("--out", type=Path, default=None, help="PNG path (default: PAIR_DIR/preview.png)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    fn = COMMANDS[args.command][0]
    try:
        return fn(args)
    except ConfigError as e:
        print(f"gcdata {args.command}: config error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"gcdata {args.command}: interrupted; finished work is kept, re-run to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
