"""Write the checkout's configs/NAME.yaml: each config's defaults as commented YAML, written from its dataclass
(:func:`gcdata.config.config_yaml`, where each default is set once). Run after changing a key:
``.venv/bin/python scripts/write_configs.py`` (``make configs``); tests/test_structure.py checks the files are current."""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def config_files() -> dict[str, str]:
    """{file name: its text} of every command's config (gcdata's and gceval's)."""
    from gcdata.cli import CONFIGS
    from gcdata.config import config_yaml
    from gceval.cli import CONFIGS as EVAL_CONFIGS

    return {f"{name}.yaml": config_yaml(cls) for name, cls in sorted({**CONFIGS, **EVAL_CONFIGS}.items())}


def main() -> int:
    out = ROOT / "configs"
    files = config_files()
    for stale in sorted(set(p.name for p in out.glob("*.yaml")) - set(files)):
        (out / stale).unlink()
        print(f"removed configs/{stale}")
    for name, text in files.items():
        (out / name).write_text(text, encoding="utf-8")
    print(f"wrote {len(files)} files to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
