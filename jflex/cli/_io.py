"""What every command shares: the `Command` record, the common options, writing results."""

from __future__ import annotations

import argparse
import sys
from typing import Callable, NamedTuple

from ..io._atomic import write_json
from ..schema import INT_MAX


class Command(NamedTuple):
    """A subcommand of ``jflex``, registered under the entry-point group ``jflex.commands``:
    its ``name``, one line of ``help``, ``add_arguments(parser)`` and ``run(args) -> exit code``;
    ``order`` places it in ``jflex --help``."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    order: int = 100


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        sys.stderr.write(f"jflex: error: {message} (see jflex --help)\n")
        raise SystemExit(2)


def add_common_arguments(p: argparse.ArgumentParser) -> None:
    """``--config``, ``--set`` and ``--json``: every command that reads a config takes them."""
    p.add_argument("--config", metavar="FILE.toml", help="config file (the paper's values are the defaults)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one config key, VALUE a TOML literal (repeatable), e.g. --set plant.gravity=9.81")
    p.add_argument("--json", metavar="FILE", help="write the results as JSON")
    p.add_argument("--force", action="store_true",
                   help="run even when the estimated time (over 12 h) or memory (over half the machine's) is refused")


def _int_type(lo: int, what: str):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
        if not lo <= v <= INT_MAX:
            raise argparse.ArgumentTypeError(f"{v} is invalid: expected {what}")
        return v

    return parse


# argparse types: one line naming the flag when the value is not an integer in range
positive_int = _int_type(1, "an integer ≥ 1")
count_int = _int_type(0, "an integer ≥ 0")
seed_int = _int_type(0, f"a seed in 0 … {INT_MAX}")


def compile_note(what: str) -> None:
    """Say, on an interactive terminal, that compilation is running and where it is cached."""
    if not sys.stderr.isatty():
        return
    from ..runs._compile_cache import cache_dir

    d = cache_dir()
    where = (f"the first run only: later runs load it from {d}" if d is not None
             else "JFLEX_CACHE_DIR=off: every run compiles")
    sys.stderr.write(f"jflex: compiling {what} ({where})\n")


def save_json(path, obj, indent: str = "  ") -> None:
    """Write ``obj`` as JSON to ``path`` (atomically), headed by ``jflex_version``, and say so."""
    from .._version import __version__

    write_json(path, {"jflex_version": __version__, **obj} if isinstance(obj, dict) else obj)
    print(f"{indent}wrote {path}")
