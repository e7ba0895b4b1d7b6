"""``jflex COMMAND``: the parser built from the registered commands, and the entry point."""

from __future__ import annotations

import os
import sys
from importlib.metadata import entry_points

from ..io._signals import Interrupted, exit_status, interrupts
from ._environment import check_environment, usable_streams, warnings_as_lines
from ._io import Command, Parser
from ._paths import check_outputs


def commands() -> list[Command]:
    """The registered commands (entry-point group ``jflex.commands``), in their help order."""
    found = [ep.load() for ep in entry_points(group="jflex.commands")]
    return sorted(found, key=lambda c: (c.order, c.name))


def build_parser(cmds: list[Command] | None = None) -> Parser:
    parser = Parser(prog="jflex", description="Simulate, design and tune controllers of flexible "
                    "manipulators (a cart carrying an N-link flexible pole), in JAX.")
    from .._version import __version__

    parser.add_argument("--version", action="version", version=f"jflex {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=Parser, metavar="COMMAND")
    for c in commands() if cmds is None else cmds:
        c.add_arguments(sub.add_parser(c.name, help=c.help))
    return parser


def main(argv=None) -> int:
    """Run ``jflex`` on ``argv``: the command's exit code. Bad input (and a file that cannot be
    read or written) is one line and exit 2; Ctrl-C, SIGTERM and SIGHUP are one line and exit
    128 + the signal's number (a run with ``--checkpoint`` keeps what it finished: `jflex.io._signals`).
    ``JFLEX_DEBUG=1`` (or ``true``) shows the traceback instead; any other value, ``0`` included,
    does not."""
    cmds = commands()
    parser = build_parser(cmds)
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)     # for a command that starts workers
    if args.command is None:
        parser.print_help()
        return 2
    command = next(c for c in cmds if c.name == args.command)
    with interrupts() as received, warnings_as_lines():
        status = _run(command, args)
        if received and status < 128:     # the interruption was swallowed inside a callback
            return _interrupted(Interrupted(received[0]))
        return status


def _run(command: Command, args) -> int:
    try:
        check_environment(args)
        check_outputs(args)        # (--config is read, and refused naming it, by jflex.resolve_config)
        return command.run(args)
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
        return _interrupted(e)
    except Exception as e:          # XLA's allocator: the run does not fit this machine
        if debug() or not _out_of_memory(e):
            raise
        sys.stderr.write(f"jflex: error: {_one_line(MemoryError())} (XLA: {_one_line(e)[:160]})\n")
        return 2


def _out_of_memory(e: Exception) -> bool:
    return type(e).__name__ == "JaxRuntimeError" and ("RESOURCE_EXHAUSTED" in str(e) or "Out of memory" in str(e))


def _interrupted(e: KeyboardInterrupt) -> int:
    """One line for an interruption (which signal, and what was kept): 128 + its number."""
    by = f" by {e.name}" if isinstance(e, Interrupted) else ""
    where = f" {e}" if str(e) else ""
    sys.stderr.write(f"jflex: interrupted{by}{where}\n")
    return exit_status(e)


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
    per core for ``jflex sweep`` (`jflex.runs._devices`; a set ``XLA_FLAGS`` wins) and JAX's
    persistent compilation cache (`jflex.runs._compile_cache`; ``JFLEX_CACHE_DIR=off`` disables it).
    A closed pipe (``jflex shaper … | head``) ends the output quietly. An interrupted run ends
    at once (``os._exit``, after flushing): XLA's threads may still be computing the chunk that
    was stopped, and the interpreter's teardown must not meet them."""
    usable_streams()
    if "sweep" in sys.argv[1:2] and not any(a.startswith("--processes") for a in sys.argv):
        # (a launcher of workers leaves the devices to them: jflex.runs._distributed.launch)
        from ..runs._devices import use_host_devices

        use_host_devices()
    from ..runs._compile_cache import use_compilation_cache

    use_compilation_cache()
    try:
        status = main()
        if sys.stdout is not None:
            sys.stdout.flush()
    except BrokenPipeError:
        # what is still buffered for the closed pipe goes nowhere, not into a traceback at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return CLOSED_PIPE
    if status >= 128:
        sys.stderr.flush()
        os._exit(status)
    return status
