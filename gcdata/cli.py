"""`gcdata` command line: thin wrappers that parse flags (derived from the config dataclasses) and call the
library."""
from __future__ import annotations

import sys
from pathlib import Path

from .clitools import CommandLine, print_config
from .render.job import RenderConfig
from .simulate.job import SimulateConfig

cli = CommandLine("gcdata", "GarmentCrafter data toolkit: render garment assets and simulate training pairs.")
CONFIGS = cli.configs  # `gcdata config NAME`
CONFIGS.update(render=RenderConfig, simulate=SimulateConfig)


def _command() -> str:
    """This command line as a dataset card records it (no machine paths)."""
    from .card import portable_command

    return portable_command([cli.prog, *cli.argv])


def _render_args(p) -> None:
    p.add_argument("inputs", nargs="+", type=Path, help="asset files or folders, then the output folder")


@cli.command("render", "render garment assets to ground-truth RGB, depth, mask, normals, cameras and mesh",
             config=RenderConfig, arguments=_render_args, progress=True)
def cmd_render(args, cfg: RenderConfig) -> int:
    from .render.job import render_dataset

    if len(args.inputs) < 2:
        print("gcdata render: give at least one input (file or folder) and the output folder", file=sys.stderr)
        return 2
    *inputs, out = args.inputs
    if cfg.samples:
        from .samples import write_samples

        if len(inputs) != 1:
            print("gcdata render --samples: give exactly one input folder to write the samples into", file=sys.stderr)
            return 2
        written = write_samples(inputs[0], seed=cfg.seed)
        print(f"wrote {len(written)} sample garments to {inputs[0]}", file=sys.stderr)
    summary = render_dataset(inputs, out, cfg, show_progress=not args.quiet, command=_command())
    print(summary.text())
    return 0 if summary.ok else 1


def _samples_args(p) -> None:
    p.add_argument("out", type=Path, help="folder to write the sample garments into")
    p.add_argument("--seed", type=int, default=0, help="seed of the procedural fabrics (default 0)")
    from .samples import GARMENT_NAMES, SAMPLE_NAMES

    p.add_argument("--garments", nargs="+", metavar="NAME", choices=list(dict.fromkeys((*SAMPLE_NAMES, *GARMENT_NAMES))),
                   help=f"which garments (default: the embedded samples, {' '.join(SAMPLE_NAMES)}); also the "
                        f"training-data garments {' '.join(n for n in GARMENT_NAMES if n not in SAMPLE_NAMES)} "
                        f"(long sleeves, shorts, and outfits: a top over a bottom)")


@cli.command("samples", "write the embedded sample garments (OBJ+MTL+PNG, GLB) into a folder", arguments=_samples_args)
def cmd_samples(args, cfg) -> int:
    from .samples import write_samples

    for p in write_samples(args.out, seed=args.seed, names=args.garments):
        print(p)
    return 0


def _simulate_args(p) -> None:
    p.add_argument("render_dir", type=Path, help="output folder of `gcdata render`")
    p.add_argument("out", type=Path, help="output folder for the pairs")


@cli.command("simulate", "replay progressive inference on rendered ground truth and write training pairs",
             config=SimulateConfig, arguments=_simulate_args, progress=True)
def cmd_simulate(args, cfg: SimulateConfig) -> int:
    from .simulate.job import simulate_dataset

    summary = simulate_dataset(args.render_dir, args.out, cfg, show_progress=not args.quiet, command=_command())
    print(summary.text())
    return 0 if summary.ok else 1


from .splits import SplitConfig  # noqa: E402  (dataclass only)


@cli.command("split", "write DATASET/splits.json: a seeded train/val/test split by asset (once; kept after)",
             config=SplitConfig, arguments=lambda p: p.add_argument(
                 "dataset", type=Path, help="output folder of `gcdata render` (or `gcdata simulate`)"))
def cmd_split(args, cfg: SplitConfig) -> int:
    from .splits import write_dataset_splits

    existed = (args.dataset / "splits.json").is_file() and not cfg.force
    path, doc = write_dataset_splits(args.dataset, cfg)
    counts = ", ".join(f"{n} {len(v)}" for n, v in doc["splits"].items())
    print(f"{path}: {'kept (exists; --force draws again)' if existed else 'written'}: {counts} "
          f"(seed {doc['seed']})")
    return 0


from .export import ExportConfig  # noqa: E402  (dataclass only)


def _export_args(p) -> None:
    p.add_argument("dataset", type=Path, help="output folder of `gcdata simulate` (pairs) or `gcdata render`")
    p.add_argument("--out", type=Path, required=True, help="folder for the shards (SHARDS/SPLIT/SPLIT-NNNNN.tar|parquet)")


@cli.command("export", "write a pairs or render folder as webdataset or Hugging Face Parquet shards, by split "
             "(resumable, deterministic) with a dataset card", config=ExportConfig, arguments=_export_args, progress=True)
def cmd_export(args, cfg: ExportConfig) -> int:
    from .export import export_dataset

    summary = export_dataset(args.dataset, args.out, cfg, show_progress=not args.quiet, command=_command())
    print(summary.text())
    return 0 if summary.ok else 1


from .variants import VariantsConfig  # noqa: E402  (dataclass only)

CONFIGS["variants"] = VariantsConfig


def _variants_args(p) -> None:
    p.add_argument("inputs", nargs="+", type=Path, help="asset files or folders (the sources), then the output folder")


@cli.command("variants", "many garments from few: procedural fabrics in the UVs, smooth deformations, plane cuts "
             "(GLB files for training data)", config=VariantsConfig, arguments=_variants_args)
def cmd_variants(args, cfg: VariantsConfig) -> int:
    from .variants import write_variants

    if len(args.inputs) < 2:
        print("gcdata variants: give at least one input (file or folder) and the output folder", file=sys.stderr)
        return 2
    *inputs, out = args.inputs
    paths = write_variants(inputs, out, cfg, log=lambda line: None)
    print(f"{len(paths)} variants in {out} ({out / 'variants.json'})")
    return 0


def _preview_args(p) -> None:
    p.add_argument("pair_dir", type=Path, help="PAIRS/ASSET folder written by `gcdata simulate`")
    p.add_argument("--out", type=Path, default=None, help="PNG path (default: PAIR_DIR/preview.png)")
    p.add_argument("--edit", default=None, help="show this edit (e0, e1, ...) of an asset simulated with --task edit")


@cli.command("preview", "write a contact sheet (PNG) of every step of one simulated asset, or of one edit",
             arguments=_preview_args)
def cmd_preview(args, cfg) -> int:
    from .preview import contact_sheet

    print(contact_sheet(args.pair_dir, args.out, args.edit))
    return 0


def _fetch_args(p) -> None:
    p.add_argument("manifest", type=Path, help="a test-set manifest (`gceval benchmark create`)")
    p.add_argument("dest", type=Path, help="folder the test set is downloaded into")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds a connection may stall (default 60)")


@cli.command("fetch", "download a test set's files from the URLs of its manifest: verified by sha256, resumed, "
                      "never fetched twice", arguments=_fetch_args)
def cmd_fetch(args, cfg) -> int:
    from .manifest import fetch

    summary = fetch(args.manifest, args.dest, args.timeout)
    print(summary.text())
    return 0 if summary.ok else 1


@cli.command("config", "print the default config (render, simulate, variants) as commented YAML, to copy "
                       "and edit",
             arguments=lambda p: p.add_argument("name", choices=sorted(CONFIGS)))
def cmd_config(args, cfg) -> int:
    return print_config(CONFIGS, args.name)


def main(argv: list[str] | None = None) -> int:
    return cli.main(argv)


if __name__ == "__main__":
    sys.exit(main())
