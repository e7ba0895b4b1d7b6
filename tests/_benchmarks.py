"""A script of ``benchmarks/`` imported by its file name (the folder is not a package), for the
tests of the functions it defines."""

import importlib.util
from pathlib import Path

FOLDER = Path(__file__).parent.parent / "benchmarks"


def benchmark(name: str):
    """The module ``benchmarks/NAME.py``, executed once more for each call."""
    spec = importlib.util.spec_from_file_location(name, FOLDER / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
