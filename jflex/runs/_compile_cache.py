"""JAX's persistent compilation cache for the command line: compiled programs are kept in a
per-user folder, so a second ``jflex`` run of the same shapes loads them instead of compiling.

``JFLEX_CACHE_DIR`` chooses the folder (default ``$XDG_CACHE_HOME/jflex/xla``, else
``~/.cache/jflex/xla``); ``JFLEX_CACHE_DIR=off`` turns the cache off. The library leaves JAX's
own settings alone: only `jflex.cli.entry` calls `use_compilation_cache`.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV = "JFLEX_CACHE_DIR"
# every program is kept: the dozens of small ones (eager operations, the design's jits) cost
# about a second of every run when compiled afresh (a second reproduce: 0.39–0.48 of the first
# with all kept, 0.45–0.57 with those under 0.2 s left out; about 1 MB in all)
MIN_COMPILE_S = 0.0


def cache_dir() -> Path | None:
    """The folder in use (None: off); an empty ``JFLEX_CACHE_DIR`` is the default, a blank one
    (spaces) or one with a control character is refused (`ValueError`)."""
    d = os.environ.get(ENV)
    if d is not None and d.strip().lower() == "off":
        return None
    if d and (not d.strip() or not d.isprintable()):
        what = "blank (only spaces)" if not d.strip() else f"{d!r}, with a control character,"
        raise ValueError(f"{ENV} is {what} not a folder name: give a folder, or off (no cache), "
                         f"or leave it empty (the default {_default()})")
    if d:
        return Path(d).expanduser()
    return _default()


def _default() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "jflex" / "xla"


def use_compilation_cache() -> Path | None:
    """Point JAX's persistent cache at `cache_dir` (before anything compiles); the folder, or
    None when off or when it cannot be created (then every run compiles, as before)."""
    try:
        d = cache_dir()
    except ValueError:
        return None             # (the command refuses it in one line: jflex.cli._environment)
    if d is None:
        return None
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    import jax

    jax.config.update("jax_compilation_cache_dir", str(d))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_S)
    return d
