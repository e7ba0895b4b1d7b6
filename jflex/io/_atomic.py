"""Atomic file writes: a temporary file beside the target, flushed to disk, renamed into place,
so a reader (or a resumed run) never sees a half-written file."""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np


def _umask() -> int:
    """The process's umask (read by setting it and setting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_file(path):
    """``with atomic_file(path) as fh:`` write bytes to ``fh``; on success the file replaces
    ``path`` in one rename (parent folders are created). The temporary file has a unique name
    beside the target (two writers never share one) and is removed if the write fails. A symlink
    is followed (its target is written, the link stays), and the file's permissions are those
    the umask gives a new file (mkstemp's own are 0600)."""
    path = Path(os.path.realpath(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_text_atomic(path, text: str) -> None:
    with atomic_file(path) as fh:
        fh.write(text.encode())


def write_json(path, obj) -> None:
    """Write ``obj`` as strict JSON atomically: NumPy arrays and scalars as lists and numbers,
    NaN and ±inf as ``null`` (strict parsers reject the ``NaN`` literal)."""
    write_text_atomic(path, json.dumps(_finite(obj), indent=2, allow_nan=False))


def _finite(o):
    """``o`` with every float that is not finite replaced by None (arrays become lists; a
    mapping, such as a `jflex.Config`, a dict)."""
    if isinstance(o, Mapping):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if isinstance(o, np.ndarray):
        return _finite(o.tolist())
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(o) else None
    if isinstance(o, (np.integer, np.bool_)):
        return o.item()
    return o
