"""What makes a checkpoint folder safe to resume from: one writer at a time (an advisory lock
that the system releases when the process ends, however it ends), a checksum in every saved
file, verified on reading, one kind of run per folder (a sweep's chunks and a tuning run's
state are never mixed), and one-line refusals that name the file.

The run's identity is the caller's `fingerprint` of its settings: `run_identity` adds what every
run shares, the jflex version and the devices the numbers were computed on."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import zipfile
from collections.abc import Mapping
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from ._atomic import atomic_file, write_text_atomic
from ._signals import Interrupted

LOCK = ".lock"
CHECKSUM = "checksum"


def fingerprint(*parts) -> str:
    """A short hash of JSON-able ``parts`` (a config, the run's settings): a checkpoint saved
    under one fingerprint is refused by a run with another."""
    key = json.dumps([_plain(p) for p in parts], sort_keys=True, default=str)
    return hashlib.sha256(key.encode()).hexdigest()[:16]


def _plain(o):
    """A mapping (a `jflex.Config`) as a dict, all the way down: its values, not its ``str``."""
    if isinstance(o, Mapping):
        return {k: _plain(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_plain(v) for v in o]
    return o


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


KIND = ".kind"
KINDS = {"sweep": "chunk_*.npz", "tuning run": "state.npz"}
"""The kinds of checkpoint folder (as `claim_folder` names them) and the files that tell one
that has no ``.kind`` marker (written before it existed)."""


def _marked(d: Path) -> str | None:
    try:
        return (d / KIND).read_text().strip()
    except (OSError, UnicodeDecodeError):
        return None


def folder_kind(directory) -> str | None:
    """The kind of checkpoint ``directory`` holds: its ``.kind`` marker's, else the kind whose
    files it holds (None: neither)."""
    d = Path(directory)
    marked = _marked(d)
    if marked in KINDS:
        return marked
    return next((k for k, pattern in KINDS.items() if any(d.glob(pattern))), None)


def claim_folder(directory, kind: str) -> None:
    """Mark ``directory`` (held under `folder_lock`) as a ``kind``'s checkpoint folder (its
    ``.kind`` file); one that holds another kind's checkpoint is refused in one line, before
    anything is written."""
    d = Path(directory)
    held = folder_kind(d)
    if held is not None and held != kind:
        raise ValueError(f"the checkpoint folder '{d}' holds a {held}'s checkpoint, not a {kind}'s: "
                         f"use another folder for the {kind}")
    if _marked(d) != kind:
        write_text_atomic(d / KIND, kind + "\n")


@contextlib.contextmanager
def folder_lock(directory, what: str = "run", claim: bool = False):
    """Hold ``directory/.lock`` for the duration; a second writer is refused in one line. The
    lock (``flock``) is the system's: a killed process leaves no stale lock. With ``claim``,
    the held folder is `claim_folder`-ed for ``what`` (a kind of `KINDS`)."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:                 # pragma: no cover - not POSIX: no lock
        if claim:
            claim_folder(d, what)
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
        if claim:
            claim_folder(d, what)
        yield
    finally:
        os.close(fd)


def interrupted(unit: str, k: int, total: int, checkpoint, run: str,
                cause: KeyboardInterrupt | None = None) -> KeyboardInterrupt:
    """The ``KeyboardInterrupt`` of a run stopped in ``unit`` ``k`` (0-based) of ``total`` (by
    ``cause``, whose signal it keeps): where it stopped and what is kept (``chunks 1–k are saved
    in 'DIR'; --resume continues``)."""
    kept = (f"{unit}s 1–{k} are saved in '{checkpoint}'; --resume continues" if checkpoint and k
            else "nothing saved" + ("" if checkpoint else f" (--checkpoint DIR makes a {run} resumable)"))
    message = f"at {unit} {k + 1} of {total}: {kept}"
    return cause.kept(message) if isinstance(cause, Interrupted) else KeyboardInterrupt(message)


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
        # (our own handle: NumPy leaves the one it opens unclosed when the zip cannot be read)
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, EOFError, ValueError, KeyError, TypeError, AttributeError, zipfile.BadZipFile) as e:
        raise ValueError(f"{what} '{path}' cannot be read ({type(e).__name__}: truncated or not "
                         f"a checkpoint); {hint}") from None
    stored = arrays.pop(CHECKSUM, None)
    if stored is None or str(stored) != _digest(arrays):
        raise ValueError(f"{what} '{path}' fails its checksum (edited or corrupted); {hint}")
    return arrays
