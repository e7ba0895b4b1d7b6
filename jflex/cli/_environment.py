"""What a ``jflex`` process meets before its command runs: its standard streams, locale, working
folder, JAX platform and cache folder, and the warnings that libraries raise while it runs.
Each problem is one line (a `ValueError`, so exit 2), never a traceback."""

from __future__ import annotations

import contextlib
import io
import os
import re
import sys
import warnings

from ..runs._compile_cache import ENV, cache_dir
from ._paths import check_output_dir


def usable_streams() -> None:
    """A closed stderr is replaced by ``/dev/null`` (nothing can be said there); a stream whose
    encoding cannot write every character (the C locale without UTF-8) writes ``\\u03b8``-style
    escapes instead of failing on the first θ."""
    if sys.stderr is None:
        sys.stderr = open(os.devnull, "w")
    for name in ("stdout", "stderr"):
        stream = getattr(sys, name)
        if isinstance(stream, io.TextIOWrapper) and not _writes_unicode(stream):
            stream.reconfigure(errors="backslashreplace")


def _writes_unicode(stream) -> bool:
    try:
        "θω≤±–".encode(stream.encoding or "ascii")
        return True
    except (UnicodeEncodeError, LookupError):
        return False


def check_environment(args) -> None:
    """Refuse, in one line, a run that cannot work here: no standard output, a deleted working
    folder, a ``JAX_PLATFORMS`` this machine cannot start, a blank ``JFLEX_CACHE_DIR``."""
    if sys.stdout is None:
        raise ValueError("standard output is closed (>&-): give the results a place, e.g. > /dev/null")
    try:
        os.getcwd()
    except FileNotFoundError:
        raise ValueError("the working folder no longer exists (deleted while the shell was in it): "
                         "cd to a folder that exists") from None
    _check_cache_dir()
    if not getattr(args, "coordinator", None):      # (a worker's flags are its launcher's)
        _check_xla_flags()
    _check_platform(args)


def _check_xla_flags() -> None:
    """A user's ``XLA_FLAGS`` that XLA would refuse: XLA parses them when JAX starts its backend
    and aborts the process on an unknown one, so they are tried first in a process of their own
    (only when set by the user; jflex's own device flags are known)."""
    from ..runs._devices import HOST_DEVICE_FLAGS

    flags = os.environ.get("XLA_FLAGS", "").strip()
    if not flags or re.fullmatch(re.escape(HOST_DEVICE_FLAGS.strip()).replace(r"\{n\}", "[0-9]+"), flags):
        return
    import subprocess

    env = dict(os.environ, JAX_PLATFORMS="cpu")
    probe = subprocess.run([sys.executable, "-c", "import jax; jax.devices()"], env=env, capture_output=True,
                           text=True, timeout=120)
    if probe.returncode != 0:
        said = [line.split("] ", 1)[-1] for line in probe.stderr.splitlines() if "XLA_FLAGS" in line]
        why = (said[-1] if said else f"JAX does not start with them: exit {probe.returncode}")[:200]
        raise ValueError(f"XLA_FLAGS='{flags}' is refused by XLA ({why}); fix or unset XLA_FLAGS")


def _check_cache_dir() -> None:
    """A ``JFLEX_CACHE_DIR`` that is set must be a folder we can use (the default folder, when
    it cannot be made, is skipped quietly: every run then compiles)."""
    d = cache_dir()
    if d is not None and os.environ.get(ENV):
        check_output_dir(d, ENV)


def _check_platform(args) -> None:
    platforms = os.environ.get("JAX_PLATFORMS", "").strip()
    if not platforms or platforms == "cpu" or getattr(args, "coordinator", None):
        return          # (a worker of a run over processes starts JAX itself: jflex.runs._distributed)
    import jax

    try:
        jax.devices()
    except Exception as e:          # JAX says RuntimeError or a bare AssertionError
        why = " ".join(str(e).split())[:200] or type(e).__name__
        raise ValueError(f"JAX_PLATFORMS='{platforms}': JAX cannot start it on this machine ({why}); "
                         f"unset JAX_PLATFORMS or set it to cpu") from None


@contextlib.contextmanager
def warnings_as_lines():
    """Within, a warning (Python's, NumPy's, SciPy's, JAX's) is one ``jflex: warning:`` line on
    stderr, each distinct one once."""
    def show(message, category, filename, lineno, file=None, line=None):
        text = " ".join(str(message).split())
        sys.stderr.write(f"jflex: warning: {text}\n")

    with warnings.catch_warnings():
        warnings.simplefilter("default")
        warnings.showwarning = show
        yield
