"""What a process meets: signals (one line, 128 + n, also when a callback swallows the
interruption), the environment (closed streams, the C locale, a deleted working folder, a JAX
platform this machine lacks, a blank cache folder) and library warnings (one ``jflex: warning:``
line each). Signals are sent from inside the run, so they arrive at a known point."""

import os
import signal
import subprocess
import sys
import warnings

import pytest

from jflex.io._signals import Interrupted, deferred, interrupts
from jflex.cli import _main
from jflex.cli._io import Command


def _with_command(monkeypatch, run):
    """``jflex probe`` running ``run(args)``, beside the registered commands."""
    cmds = _main.commands() + [Command("probe", "a test's command", lambda p: None, run)]
    monkeypatch.setattr(_main, "commands", lambda: cmds)


class _SignalInDel:
    """Sends ``signum`` to this process from ``__del__``: the handler's exception is raised
    inside the finaliser, which Python reports as unraisable and swallows (as a callback from
    C inside JAX does)."""

    def __init__(self, signum):
        self.signum = signum

    def __del__(self):
        os.kill(os.getpid(), self.signum)
        for _ in range(100):        # bytecodes for the handler to run in this frame
            pass


def test_an_interruption_swallowed_by_a_callback_still_ends_the_run_as_interrupted(monkeypatch, capsys):
    def run(args):
        _SignalInDel(signal.SIGINT)     # dropped at once: __del__ runs here
        print("the command went on")
        return 0

    _with_command(monkeypatch, run)
    assert _main.main(["probe"]) == 130
    out, err = capsys.readouterr()
    assert "the command went on" in out             # it was swallowed: the command finished
    assert err.strip().splitlines() == ["jflex: interrupted by SIGINT"], err
    assert "Exception ignored" not in err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_each_signal_is_one_line_and_128_plus_n(sig, monkeypatch, capsys):
    def run(args):
        os.kill(os.getpid(), sig)
        for _ in range(100):
            pass
        raise AssertionError("the signal did not stop the command")

    _with_command(monkeypatch, run)
    assert _main.main(["probe"]) == 128 + sig
    assert capsys.readouterr().err.strip().splitlines() == [f"jflex: interrupted by {sig.name}"]


def test_handlers_are_restored_after_the_run():
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    with interrupts():
        assert signal.getsignal(signal.SIGTERM) is not before[signal.SIGTERM]
    assert {s: signal.getsignal(s) for s in before} == before


def test_a_signal_during_cleanup_waits_and_is_dropped():
    with interrupts() as received:
        with deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(100):
                pass
        for _ in range(100):
            pass
    assert received == []           # blocked, then consumed: the cleanup was not interrupted


def test_a_signal_handed_to_another_thread_ends_a_wait_for_a_thread():
    """The kernel may hand a process's SIGTERM to any thread that does not block it (JAX's, in a
    worker waiting for its peers), and that does not wake a main thread blocked in one long
    wait: `join_responsively` must still raise while the waited-for thread runs. The helper
    sends the signal to itself (``pthread_kill``) once the main thread is inside the join; the
    waited-for thread ends only when released, or after 60 s (a wait that is not woken raises
    only then, with the thread finished: the failure)."""
    import threading

    from jflex.io._signals import join_responsively

    release, finished, entered = threading.Event(), threading.Event(), threading.Event()

    class Waited(threading.Thread):
        def join(self, timeout=None):
            entered.set()
            super().join(timeout)

    def helper():
        entered.wait(60.0)
        signal.pthread_kill(threading.get_ident(), signal.SIGTERM)

    waited = Waited(target=lambda: (release.wait(60.0), finished.set()), daemon=True)
    with interrupts() as received:
        waited.start()
        threading.Thread(target=helper, daemon=True).start()
        try:
            with pytest.raises(Interrupted):
                join_responsively(waited, 120.0)
            ended_first = finished.is_set()
        finally:
            release.set()
    assert received == [signal.SIGTERM] and not ended_first


def test_interrupted_keeps_its_signal_when_it_says_what_was_kept():
    e = Interrupted(signal.SIGHUP).kept("chunks 1–3 are saved")
    assert isinstance(e, KeyboardInterrupt) and e.exit_status == 129 and str(e) == "chunks 1–3 are saved"


def test_a_library_warning_is_one_jflex_warning_line(monkeypatch, capsys):
    def run(args):
        import numpy as np

        np.float64(1e308) * np.float64(10.0)        # NumPy's RuntimeWarning: overflow
        warnings.warn("something odd\n  on two lines", UserWarning)
        return 0

    _with_command(monkeypatch, run)
    assert _main.main(["probe"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["jflex: warning: overflow encountered in scalar multiply",
                   "jflex: warning: something odd on two lines"], err


def _jflex(args, env=None, **kw):
    """The console script's code path (`jflex.cli._main.entry`) in a fresh interpreter."""
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "JFLEX_CACHE_DIR": "off", **(env or {})}
    code = "import sys; from jflex.cli._main import entry; sys.exit(entry())"
    return subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True, text=True,
                          timeout=300, **kw)


def _one_error_line(p, *words):
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and lines[0].startswith("jflex: error:"), (p.returncode, p.stderr)
    assert all(w in lines[0] for w in words), lines[0]
    assert "Traceback" not in p.stderr


def test_a_platform_this_machine_lacks_is_one_line():
    _one_error_line(_jflex(["modes"], env={"JAX_PLATFORMS": "cuda"}), "JAX_PLATFORMS='cuda'")


def test_a_blank_cache_folder_is_one_line_and_creates_nothing(tmp_path):
    _one_error_line(_jflex(["modes"], env={"JFLEX_CACHE_DIR": "   "}, cwd=tmp_path), "JFLEX_CACHE_DIR")
    assert list(tmp_path.iterdir()) == []


def test_a_closed_stdout_is_one_line():
    code = "import sys; from jflex.cli._main import entry; sys.exit(entry())"
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "JFLEX_CACHE_DIR": "off"}
    # the shell closes fd 1 before Python starts, as `jflex modes >&-` does: sys.stdout is None
    p = subprocess.run(["sh", "-c", 'exec "$0" "$@" >&-', sys.executable, "-c", code, "modes"],
                       env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, timeout=300)
    _one_error_line(p, "standard output is closed")


def test_a_deleted_working_folder_is_one_line(tmp_path):
    gone = tmp_path / "gone"
    gone.mkdir()
    code = ("import os, sys; os.chdir(sys.argv[1]); os.rmdir(sys.argv[1]); "
            "from jflex.cli._main import entry; sys.argv[1:] = ['modes']; sys.exit(entry())")
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "JFLEX_CACHE_DIR": "off"}
    p = subprocess.run([sys.executable, "-c", code, str(gone)], env=env, capture_output=True, text=True, timeout=300)
    _one_error_line(p, "working folder")


def test_the_c_locale_without_utf8_prints_escapes_not_an_error():
    p = _jflex(["modes"], env={"LC_ALL": "C", "LANG": "C", "PYTHONUTF8": "0", "PYTHONCOERCECLOCALE": "0",
                               "PYTHONIOENCODING": ""})
    assert p.returncode == 0 and p.stderr == "", p.stderr
    assert "\\u03c9_n" in p.stdout or "ω_n" in p.stdout, p.stdout
