"""``jflex COMMAND``: the parser built from the registered commands, and the entry point."""

from __future__ import annotations

import os
import sys
from importlib.metadata import entry_points

from ._io import Command, Parser


def commands() -> list[Command]:
    """The registered commands (entry-point group ``jflex.commands``), in their help order."""
    found = [ep.load() for ep in entry_points(group="jflex.commands")]
    return sorted(found, key=lambda c: (c.order, c.name))


def build_parser(cmds: list[Command] | None = None) -> Parser:
    parser = Parser(prog="jflex", description="Simulate, design and tune controllers of flexible "
                    "manipulators (a cart carrying an N-link flexible pole), in JAX.")
    sub = parser.add_subparsers(dest="command", parser_class=Parser, metavar="COMMAND")
    for c in commands() if cmds is None else cmds:
        c.add_arguments(sub.add_parser(c.name, help=c.help))
    return parser


def main(argv=None) -> int:
    """Run ``jflex`` on ``argv``: the command's exit code; bad input is one line and exit 2."""
    cmds = commands()
    parser = build_parser(cmds)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return next(c for c in cmds if c.name == args.command).run(args)
    except ValueError as e:
        sys.stderr.write(f"jflex: error: {e}\n")
        return 2


# the exit status of a writer whose reader went away, as a shell reports a SIGPIPE (128 + 13)
CLOSED_PIPE = 141


def entry() -> int:
    """The ``jflex`` console script: `main` on ``sys.argv``, with one single-threaded CPU device
    per core for ``jflex sweep`` (`jflex._devices`; a set ``XLA_FLAGS`` wins). A closed pipe
    (``jflex shaper … | head``) ends the output quietly."""
    if "sweep" in sys.argv[1:2]:
        from .._devices import use_host_devices

        use_host_devices()
    try:
        status = main()
        sys.stdout.flush()
        return status
    except BrokenPipeError:
        # what is still buffered for the closed pipe goes nowhere, not into a traceback at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return CLOSED_PIPE
