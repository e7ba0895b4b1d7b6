"""Output paths checked before any computation: a file flag must not name a folder, a folder
flag must not name a file, and the place must be writable (nothing is created by the check)."""

from __future__ import annotations

import os
from pathlib import Path

# the flags that name files and folders written by some command (argparse's attribute names)
OUTPUT_FILES = {"json": "--json", "plot": "--plot", "npz": "--npz", "write_config": "--write-config",
                "out_file": "--out"}
OUTPUT_DIRS = {"out": "--out", "checkpoint": "--checkpoint"}


def _existing_ancestor(p: Path) -> Path:
    p = p.absolute()
    while not p.exists():
        p = p.parent
    return p


def _writable_place(p: Path, flag: str) -> None:
    """The nearest existing folder at or above ``p`` is a folder we may write in."""
    anc = _existing_ancestor(p)
    if not anc.is_dir():
        raise ValueError(f"{flag} '{p}': '{anc}' is a file, so nothing can be created below it")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} '{p}': the folder '{anc}' is not writable")


def _plain_name(path, flag: str, what: str) -> None:
    """A name that is UTF-8 text without control characters."""
    text = str(path)
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise ValueError(f"{flag} {text.encode('utf-8', 'surrogateescape')!r} is not UTF-8 text (a byte of the name "
                         f"is no character): give a UTF-8 {what} name") from None
    if not text.isprintable():
        raise ValueError(f"{flag} {text!r} holds a control character (a line break, a tab): give a plain {what} name")


def check_output_file(path, flag: str) -> None:
    """A file we may write (a symlink is followed: its target is written, the link kept)."""
    p = Path(path)
    if p.is_symlink():
        try:
            os.path.realpath(p, strict=True)
        except FileNotFoundError:
            pass                # a dangling link: its target is created
        except OSError as e:
            raise ValueError(f"{flag} '{path}' is a symlink that cannot be followed ({e.strerror or e})") from None
    if str(path) == "" or p.is_dir():
        raise ValueError(f"{flag} '{path}' is a folder (or empty): give a file name")
    _plain_name(path, flag, "file")
    if p.exists() and not p.is_file():
        raise ValueError(f"{flag} '{path}' is not a regular file (a device, FIFO or socket): jflex writes "
                         f"its files whole, by renaming a finished one into place; give a file name")
    if p.exists() and not os.access(p, os.W_OK):
        raise ValueError(f"{flag} '{path}' exists and is not writable")
    _writable_place(p.parent, flag)


def check_output_dir(path, flag: str) -> None:
    p = Path(path)
    _plain_name(path, flag, "folder")
    if str(path) == "" or (p.exists() and not p.is_dir()):
        raise ValueError(f"{flag} '{path}' is a file (or empty): give a folder")
    _writable_place(p, flag)


def _same_file(a, b) -> bool:
    return os.path.realpath(a) == os.path.realpath(b)


# the figures `jflex reproduce` writes into --out (jflex.plots.paper_figures and margins_figure)
REPRODUCE_FIGURES = [f"fig{i}.png" for i in range(5, 10)] + ["margins.png"]


def validation_plot_path(plot: str) -> str:
    """Where ``jflex identify --plot FILE.png --validate …`` draws the validation: FILE_validation.png."""
    p = Path(plot)
    return str(p.with_name(f"{p.stem}_validation{p.suffix or '.png'}"))


def default_outputs(args) -> list[tuple[str, str]]:
    """The files a command writes where no flag names them: tune's plot and sweep's ``.npz``
    beside ``--json``, reproduce's figures in ``--out``."""
    json = getattr(args, "json", None)
    if args.command == "tune" and json and not args.plot:
        return [("the default --plot (beside --json)", str(Path(json).with_suffix(".png")))]
    if args.command == "sweep" and json and not args.npz:
        return [("the default --npz (beside --json)", str(Path(json).with_suffix(".npz")))]
    if args.command == "identify" and args.plot and args.validate:
        return [("the validation figure beside --plot", validation_plot_path(args.plot))]
    if args.command == "reproduce" and not args.no_plots:
        return [(f"the figure {name} of --out", str(Path(args.out) / name)) for name in REPRODUCE_FIGURES]
    return []


def _distinct(args) -> None:
    """No two outputs name one file, a default path lands on no named output, and no output
    names an input (the config, a record)."""
    outputs = [(flag, getattr(args, attr)) for attr, flag in OUTPUT_FILES.items() if getattr(args, attr, None)]
    folders = [(flag, getattr(args, attr)) for attr, flag in OUTPUT_DIRS.items()
               if attr != "out" and getattr(args, attr, None)]
    for i, (flag, path) in enumerate(outputs):
        for other, opath in outputs[i + 1:] + default_outputs(args) + folders:
            if _same_file(path, opath):
                raise ValueError(f"{flag} and {other} both name '{path}': one would overwrite the other")
    check_not_inputs(outputs, input_files(args))


def input_files(args) -> list[tuple[str, str]]:
    """The files a command line names to be read: ``--config``, records, a ``--case`` shaper
    file, ``--identified``."""
    named = [("--config", getattr(args, "config", None)), ("--identified", getattr(args, "identified", None))]
    case = getattr(args, "case", None)
    if case and os.path.lexists(case):
        named.append(("--case", case))
    return ([(w, p) for w, p in named if p] + [("a record", r) for r in getattr(args, "records", None) or []]
            + [("a --validate record", r) for r in getattr(args, "validate", None) or []])


def check_not_inputs(outputs: list[tuple[str, str]], inputs: list[tuple[str, str]]) -> None:
    """No output (flag, path) names one of the inputs (what, path)."""
    for flag, path in outputs:
        for what, ipath in inputs:
            if ipath and _same_file(path, ipath):
                raise ValueError(f"{flag} '{path}' is also this run's input ({what}): it would be overwritten")


def check_outputs(args) -> None:
    """Every output flag of a parsed command line, before the command runs."""
    _distinct(args)
    for attr, flag in OUTPUT_FILES.items():
        if getattr(args, attr, None) is not None:
            check_output_file(getattr(args, attr), flag)
    for attr, flag in OUTPUT_DIRS.items():
        if attr == "out" and getattr(args, "no_plots", False):
            continue        # no figures, so the folder is not written
        if getattr(args, attr, None) is not None:
            check_output_dir(getattr(args, attr), flag)
