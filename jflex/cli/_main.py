"""``jflex COMMAND``: the parser built from the registered commands, and the entry point."""

from __future__ import annotations

import os
import sys
from importlib.metadata import entry_points

from ._io import Command, Parser
from ._paths import check_outputs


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


# the exit status after Ctrl-C, as a shell reports a SIGINT (128 + 2)
INTERRUPTED = 130


def main(argv=None) -> int:
    """Run ``jflex`` on ``argv``: the command's exit code. Bad input (and a file that cannot be
    read or written) is one line and exit 2; Ctrl-C is one line and exit 130 (a run with
    ``--checkpoint`` keeps what it finished). ``JFLEX_DEBUG=1`` (or ``true``) shows the
    traceback instead; any other value, ``0`` included, does not."""
    cmds = commands()
    parser = build_parser(cmds)
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)     # for a command that starts workers
    if args.command is None:
        parser.print_help()
        return 2
    try:
        check_outputs(args)        # (--config is read, and refused naming it, by jflex.resolve_config)
        return next(c for c in cmds if c.name == args.command).run(args)
    except BrokenPipeError:
        raise                           # the reader went away: `entry` ends quietly
    except (ValueError, OSError, MemoryError) as e:
        if debug():
            raise
        sys.stderr.write(f"jflex: error: {_one_line(e)}\n")
        return 2
    except KeyboardInterrupt as e:
        if debug():
            raise
        where = f" {e}" if str(e) else ""
        sys.stderr.write(f"jflex: interrupted{where}\n")
        return INTERRUPTED


def debug() -> bool:
    """``JFLEX_DEBUG`` asks for tracebacks: ``1`` or ``true`` (any case), nothing else."""
    return os.environ.get("JFLEX_DEBUG", "").strip().lower() in ("1", "true")


def _one_line(e: BaseException) -> str:
    if isinstance(e, MemoryError):
        return f"out of memory ({e or 'the run is too large for this machine'}); make it smaller"
    if isinstance(e, OSError) and e.filename is not None:
        return f"{e.strerror or e}: '{e.filename}'"
    return " ".join(str(e).split()) or type(e).__name__


# the exit status of a writer whose reader went away, as a shell reports a SIGPIPE (128 + 13)
CLOSED_PIPE = 141


def entry() -> int:
    """The ``jflex`` console script: `main` on ``sys.argv``, with one single-threaded CPU device
    per core for ``jflex sweep`` (`jflex._devices`; a set ``XLA_FLAGS`` wins) and JAX's
    persistent compilation cache (`jflex._compile_cache`; ``JFLEX_CACHE_DIR=off`` disables it).
    A closed pipe (``jflex shaper … | head``) ends the output quietly."""
    if "sweep" in sys.argv[1:2] and not any(a.startswith("--processes") for a in sys.argv):
        # (a launcher of workers leaves the devices to them: jflex._distributed.launch)
        from .._devices import use_host_devices

        use_host_devices()
    from .._compile_cache import use_compilation_cache

    use_compilation_cache()
    try:
        status = main()
        sys.stdout.flush()
        return status
    except BrokenPipeError:
        # what is still buffered for the closed pipe goes nowhere, not into a traceback at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return CLOSED_PIPE
