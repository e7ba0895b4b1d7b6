"""What makes a checkpoint folder safe to resume from: one writer at a time (an advisory lock
that the system releases when the process ends, however it ends), a checksum in every saved
file, verified on reading, and one-line refusals that name the file.

The run's identity (its fingerprint) is the caller's: `run_identity` adds what every run shares,
the jflex version and the devices the numbers were computed on."""

from __future__ import annotations

import contextlib
import hashlib
import os
import zipfile
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from ._atomic import atomic_file

LOCK = ".lock"
CHECKSUM = "checksum"


def run_identity() -> dict:
    """The jflex version and the device count and kind, for a run's fingerprint: a chunk computed
    on another build or another sharding is not mixed into this run."""
    import jax

    try:
        v = version("jflex")
    except PackageNotFoundError:        # pragma: no cover - a source tree not installed
        v = "unknown"
    return {"jflex": v, "devices": jax.device_count(), "processes": jax.process_count(),
            "platform": jax.devices()[0].platform}


@contextlib.contextmanager
def folder_lock(directory, what: str = "run"):
    """Hold ``directory/.lock`` for the duration; a second writer is refused in one line. The
    lock (``flock``) is the system's: a killed process leaves no stale lock."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:                 # pragma: no cover - not POSIX: no lock
        yield
        return
    fd = os.open(d / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            other = os.pread(fd, 64, 0).decode(errors="replace").strip()
            raise ValueError(f"the checkpoint folder '{d}' is in use by another {what} "
                             f"(process {other or '?'}); wait for it or use another folder") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        yield
    finally:
        os.close(fd)


def interrupted(unit: str, k: int, total: int, checkpoint, run: str) -> KeyboardInterrupt:
    """The ``KeyboardInterrupt`` of a run stopped in ``unit`` ``k`` (0-based) of ``total``: where it
    stopped and what is kept (``chunks 1–k are saved in 'DIR'; --resume continues``)."""
    kept = (f"{unit}s 1–{k} are saved in '{checkpoint}'; --resume continues" if checkpoint and k
            else "nothing saved" + ("" if checkpoint else f" (--checkpoint DIR makes a {run} resumable)"))
    return KeyboardInterrupt(f"at {unit} {k + 1} of {total}: {kept}")


def _digest(arrays: dict) -> str:
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(k.encode() + str(a.dtype).encode() + str(a.shape).encode() + a.tobytes())
    return h.hexdigest()


def save_checked(path, **arrays) -> None:
    """``np.savez`` of ``arrays`` with their checksum, atomically."""
    with atomic_file(path) as fh:
        np.savez(fh, **arrays, **{CHECKSUM: np.asarray(_digest(arrays))})


def load_checked(path, what: str = "checkpoint file") -> dict:
    """The arrays saved by `save_checked`; a truncated, garbled or edited file is refused with
    a one-line ``ValueError`` naming it."""
    hint = "delete it to recompute, or use another folder"
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile) as e:
        raise ValueError(f"{what} '{path}' cannot be read ({type(e).__name__}: truncated or not "
                         f"a checkpoint); {hint}") from None
    stored = arrays.pop(CHECKSUM, None)
    if stored is None or str(stored) != _digest(arrays):
        raise ValueError(f"{what} '{path}' fails its checksum (edited or corrupted); {hint}")
    return arrays
