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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gcdata", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("render", help=COMMANDS["render"][1])
    _add_render_args(p)
    p = sub.add_parser("samples", help=COMMANDS["samples"][1])
    p.add_argument("out", type=Path)
    p.add_argument("--seed", type=int, default=0)
    for name, (fn, help_text) in COMMANDS.items():
        if name not in ("render", "samples"):
            fn.add_arguments(sub.add_parser(name, help=help_text))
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
