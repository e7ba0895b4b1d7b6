"""The ``jflex`` command line."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        sys.stderr.write(f"jflex: error: {message} (see jflex --help)\n")
        raise SystemExit(2)


def _common(p):
    p.add_argument("--config", metavar="FILE.toml", help="config file (the paper's values are the defaults)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one config key, VALUE a TOML literal (repeatable), e.g. --set plant.gravity=9.81")
    p.add_argument("--json", metavar="FILE", help="write the results as JSON")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="jflex", description="Simulate, design and tune controllers of flexible "
                     "manipulators (a cart carrying an N-link flexible pole), in JAX.")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    rep = sub.add_parser("reproduce", help="the paper's Tables I–IV and Figures 5–9")
    _common(rep)
    rep.add_argument("--out", default="jflex-out", metavar="DIR", help="folder for the figures (default jflex-out/)")
    rep.add_argument("--no-plots", action="store_true", help="skip the figures")
    modes = sub.add_parser("modes", help="natural frequencies and mode shapes of the open-loop plant")
    _common(modes)
    modes.add_argument("--fixed-base", action="store_true", help="hold the cart still (the pole alone)")
    modes.add_argument("--no-gravity", action="store_true", help="set gravity to zero")
    modes.add_argument("--plot", metavar="FILE.png", help="plot the mode shapes")
    modes.add_argument("--count", type=int, default=6, metavar="K", help="modes to print (default 6)")
    sh = sub.add_parser("shaper", help="an input shaper: zv, zvd, zvdd, mzv, ei, 2hump_ei, 3hump_ei for a "
                        "mode, or robust (the shortest shaper for bands of frequency error, by gradient)")
    sh.add_argument("name", choices=["zv", "zvd", "zvdd", "mzv", "ei", "2hump_ei", "3hump_ei", "robust"])
    sh.add_argument("--omega-n", type=float, metavar="W", help="natural frequency, rad/s (named shapers)")
    sh.add_argument("--mode", action="append", default=[], metavar="W,Z",
                    help="robust: a mode, ω_n rad/s and ζ (repeatable, one --band each)")
    sh.add_argument("--band", action="append", default=[], metavar="LOW:HIGH",
                    help="robust: the band of ω/ω_n of the matching --mode where V ≤ vtol")
    sh.add_argument("--starts", type=int, default=64, metavar="N", help="robust: random starts (default 64)")
    sh.add_argument("--seed", type=int, default=0, metavar="S", help="robust: seed of the starts")
    sh.add_argument("--zeta", type=float, default=0.0, metavar="Z", help="damping ratio in [0, 1)")
    sh.add_argument("--vtol", type=float, default=0.05, metavar="V", help="vibration limit (default 0.05)")
    sh.add_argument("--json", metavar="FILE")
    sh.add_argument("--plot", metavar="FILE.png", help="sensitivity curve against ZVD and EI")
    from tuning.cli import add_parser as tune_parser

    tune_parser(sub, _common)
    from .sweep_cli import add_parser as sweep_parser

    sweep_parser(sub, _common)
    return parser


def _cmd_reproduce(args) -> int:
    from .reproduce import reproduce

    return reproduce(args)


def _cmd_modes(args) -> int:
    from .modes import modes

    return modes(args)


def _cmd_shaper(args) -> int:
    from .shaper_cli import shaper

    return shaper(args)


def _cmd_sweep(args) -> int:
    from .sweep_cli import sweep

    return sweep(args)


def _cmd_tune(args) -> int:
    from tuning.cli import tune

    return tune(args)


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return {"reproduce": _cmd_reproduce, "modes": _cmd_modes, "shaper": _cmd_shaper,
                "tune": _cmd_tune, "sweep": _cmd_sweep}[args.command](args)
    except ValueError as e:
        sys.stderr.write(f"jflex: error: {e}\n")
        return 2


def entry() -> int:
    """The ``jflex`` console script: `main` on ``sys.argv``, with one single-threaded CPU device
    per core for ``jflex sweep`` (`jflex._devices`; a set ``XLA_FLAGS`` wins)."""
    if "sweep" in sys.argv[1:2]:
        from ._devices import use_host_devices

        use_host_devices()
    return main()


def write_json(path, obj) -> None:
    """Write JSON atomically (a temporary file renamed into place)."""
    from ._atomic import write_text_atomic

    write_text_atomic(path, json.dumps(obj, indent=2, default=_default))


def _default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o)}")


if __name__ == "__main__":
    raise SystemExit(entry())
