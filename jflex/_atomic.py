"""Atomic file writes: a temporary file beside the target, flushed to disk, renamed into place,
so a reader (or a resumed run) never sees a half-written file."""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path

import numpy as np


@contextlib.contextmanager
def atomic_file(path):
    """``with atomic_file(path) as fh:`` write bytes to ``fh``; on success the file replaces
    ``path`` in one rename (parent folders are created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        yield fh
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def write_text_atomic(path, text: str) -> None:
    with atomic_file(path) as fh:
        fh.write(text.encode())


def write_json(path, obj) -> None:
    """Write ``obj`` as JSON atomically (NumPy arrays and scalars as lists and numbers)."""
    write_text_atomic(path, json.dumps(obj, indent=2, default=_plain))


def _plain(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o)}")
