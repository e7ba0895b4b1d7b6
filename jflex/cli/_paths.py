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


def check_output_file(path, flag: str) -> None:
    p = Path(path)
    if str(path) == "" or p.is_dir():
        raise ValueError(f"{flag} '{path}' is a folder (or empty): give a file name")
    if p.exists() and not os.access(p, os.W_OK):
        raise ValueError(f"{flag} '{path}' exists and is not writable")
    _writable_place(p.parent, flag)


def check_output_dir(path, flag: str) -> None:
    p = Path(path)
    if str(path) == "" or (p.exists() and not p.is_dir()):
        raise ValueError(f"{flag} '{path}' is a file (or empty): give a folder")
    _writable_place(p, flag)


def _same_file(a, b) -> bool:
    return os.path.realpath(a) == os.path.realpath(b)


def _distinct(args) -> None:
    """No two outputs name one file, and no output names an input (the config, a record)."""
    outputs = [(flag, getattr(args, attr)) for attr, flag in OUTPUT_FILES.items() if getattr(args, attr, None)]
    inputs = [("--config", getattr(args, "config", None))] + [("a record", r) for r in getattr(args, "records", None) or []]
    for i, (flag, path) in enumerate(outputs):
        for other, opath in outputs[i + 1:]:
            if _same_file(path, opath):
                raise ValueError(f"{flag} and {other} both name '{path}': one would overwrite the other")
        for what, ipath in inputs:
            if ipath and _same_file(path, ipath):
                raise ValueError(f"{flag} '{path}' is {what} of this run: it would be overwritten")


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
