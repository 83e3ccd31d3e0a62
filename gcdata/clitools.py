"""The one way both command lines (``gcdata``, ``gceval``) declare their commands.

A command is a function ``run(args, cfg) -> exit status`` registered with :meth:`CommandLine.command`, optionally
with a config dataclass (its keys become flags, see :func:`gcdata.config.add_config_flags`, plus ``--config FILE``)
and a function adding positional arguments. :meth:`CommandLine.main` parses, loads the config (the dataclass's
defaults, then ``--config``, then the flags), runs the command and turns every user-facing error
(:class:`gcdata.errors.GcdataError`) into one line on stderr with exit status 2. Batch commands return 1 when an
asset failed.
"""
from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from .config import add_config_flags, config_yaml, load_config, overrides_from_args
from .errors import ConfigError, GcdataError


DISTRIBUTION = "garmentcrafter-toolkit"  # the name pip knows both packages by


def package_version() -> str:
    """The installed distribution's version (importlib.metadata), for ``--version``."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(DISTRIBUTION)
    except PackageNotFoundError:
        return "(not installed: run from a source tree)"


@dataclass
class Command:
    name: str
    help: str
    run: Callable  # run(args, cfg) -> int
    config: type | None = None
    arguments: Callable[[argparse.ArgumentParser], object] | None = None
    progress: bool = False  # adds --quiet (no progress bars)
    epilog: Callable[[list[str]], str | None] | None = None  # more --help text, from the command line given


class CommandLine:
    def __init__(self, prog: str, description: str):
        self.prog = prog
        self.description = description
        self.commands: dict[str, Command] = {}
        self.configs: dict[str, type] = {}  # PROG config NAME: the config classes by name

    def command(self, name: str, help: str, config: type | None = None,
                arguments: Callable[[argparse.ArgumentParser], object] | None = None, progress: bool = False,
                epilog: Callable[[list[str]], str | None] | None = None):
        """Decorator registering ``run(args, cfg)`` as ``PROG NAME``; ``epilog(argv)``: text --help adds after the
        flags (what depends on other flags given, such as the chosen method's own options)."""
        def deco(fn):
            self.commands[name] = Command(name, help, fn, config, arguments, progress, epilog)
            return fn
        return deco

    def parser(self) -> argparse.ArgumentParser:
        parser = argparse.ArgumentParser(prog=self.prog, description=self.description)
        parser.add_argument("--version", action="version", version=f"{self.prog} ({DISTRIBUTION}) {package_version()}")
        sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
        asks_help = any(a in ("-h", "--help") for a in getattr(self, "argv", []))
        for c in self.commands.values():
            epilog = c.epilog(list(self.argv)) if c.epilog is not None and asks_help else None
            p = sub.add_parser(c.name, help=c.help, description=c.help, epilog=epilog,
                               formatter_class=argparse.RawDescriptionHelpFormatter if epilog else
                               argparse.HelpFormatter)
            if c.arguments is not None:
                c.arguments(p)
            if c.config is not None:
                named = [n for n, cls in self.configs.items() if cls is c.config]
                shown = "none, the built-in defaults apply" + (
                    f" (`{self.prog} config {named[0]}` prints them as YAML)" if named else "")
                p.add_argument("--config", type=Path, default=None, help=f"YAML config; default: {shown}")
                add_config_flags(p, c.config)
            if c.progress:
                p.add_argument("--quiet", action="store_true", help="no progress bars")
        return parser

    def main(self, argv: list[str] | None = None) -> int:
        """Run the command ``argv`` names; its exit status."""
        self.argv = list(sys.argv[1:] if argv is None else argv)  # what a dataset card records as its command
        try:
            status = self._main(argv)
            sys.stdout.flush()  # a reader that went away is noticed here, not in the flush at exit
            return status
        except BrokenPipeError:
            # the reader went away (`| head`): end quietly. The Python docs' recipe (library/signal.html, "Note on
            # SIGPIPE"): point stdout at devnull so that the flush at exit does not raise again
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            return 1

    def _main(self, argv: list[str] | None) -> int:
        args = self.parser().parse_args(argv)
        c = self.commands[args.command]
        try:
            cfg: Any = None
            if c.config is not None:
                cfg = load_config(c.config, args.config, overrides_from_args(args, c.config))
            return int(c.run(args, cfg) or 0)
        except ConfigError as e:
            print(f"{self.prog} {c.name}: config error: {e}", file=sys.stderr)
            return 2
        except GcdataError as e:
            print(f"{self.prog} {c.name}: error: {e}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print(f"{self.prog} {c.name}: interrupted; finished work is kept, re-run to resume", file=sys.stderr)
            return 130


def print_config(config_classes: dict[str, type], name: str) -> int:
    """Print the defaults of config ``name`` as YAML (for ``PROG config NAME``)."""
    if name not in config_classes:
        raise ConfigError(f"no config named {name!r}; known: {', '.join(sorted(config_classes))}")
    sys.stdout.write(config_yaml(config_classes[name]))
    return 0
