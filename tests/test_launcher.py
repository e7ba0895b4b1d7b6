"""The launcher of ``jflex sweep --processes N`` and a hand-started worker's addresses.

Bad addresses, ports, process counts and indices are one line and exit 2, before any worker or
JAX starts. A sweep's launcher stopped by SIGTERM ends every worker and exits 143 in one line,
leaving its finished chunks (``--resume`` then finishes to the same numbers as an uninterrupted
run); killed by SIGKILL, its workers end too (``PR_SET_PDEATHSIG``).

The tests synchronise on events, never on sleeps: a chunk's save is the rename of its file into
the checkpoint folder, which the test waits for with inotify (Linux), and a process's end with a
pidfd; the timeouts below are only safety nets against a hang.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import uuid
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from jflex.runs import _distributed as dist
from _processes import SAFETY_S, Saves, carrying, xla_cache, ended, running_with, wait_ended, workers_of

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="inotify, pidfd and /proc: Linux")


# 64 samples in 16 chunks of 4 (2 per device: one device in each of 2 workers); the test stops
# the run once its first chunk is saved, and the 15 others (seconds) leave the signal ample time
SWEEP = ["sweep", "--samples", "64", "--chunk", "4", "--seed", "3", "--vary", "plant.cart_mass=0.8:1.2",
         "--set", "simulation.t_final=2.0", "--no-progress"]
CHUNKS = 16
SMALL = ["sweep", "--samples", "4", "--vary", "plant.cart_mass=0.9:1.1", "--no-progress"]


def _jflex(*argv, cache, marker="", **kw):
    """``jflex ARGV`` as a user runs it, with ``cache`` as its compilation cache (and ``marker`` as
    ``JFLEX_TEST_MARKER`` in its environment, which every process it starts inherits)."""
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env["JFLEX_CACHE_DIR"] = xla_cache(cache)
    if marker:
        env["JFLEX_TEST_MARKER"] = marker
    return subprocess.Popen([sys.executable, "-m", "jflex.cli", *argv], env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.strip()]


# --- bad input: one line, exit 2 ---------------------------------------------------------------

def _worker(address, n="2", i="1"):
    return ["--coordinator", address, "--num-processes", n, "--process-id", i]


BAD = [  # (arguments after SMALL, what the one line must contain)
    (_worker("foo"), "--coordinator 'foo' is invalid: expected HOST:PORT"),
    (_worker("host:"), "--coordinator 'host:' is invalid: expected HOST:PORT"),
    (_worker(":123"), "--coordinator ':123' is invalid: expected HOST:PORT"),
    (_worker("a:b:c"), "--coordinator 'a:b:c' is invalid: expected HOST:PORT"),
    (_worker("localhost:abc"), "the port 'abc' is invalid: expected an integer 1 … 65535"),
    (_worker("localhost:99999"), "the port '99999' is invalid: expected an integer 1 … 65535"),
    (_worker("localhost:0"), "the port '0' is invalid"),
    (_worker("localhost:-1"), "the port '-1' is invalid"),
    (_worker("[zz]:1234"), "'[zz]' is not an IPv6 address"),
    (_worker("nosuch.invalid:1234"), "the host 'nosuch.invalid' "),      # cannot be resolved / did not resolve in 5 s
    (_worker("localhost:{busy}", i="0"), "port {busy} is already in use"),  # process 0 serves the coordinator there
    (_worker("localhost:1234", i="2"), "--process-id 2 is invalid: expected 0 … 1"),
    (_worker("localhost:1234", i="-1"), "argument --process-id"),
    (_worker("localhost:1234", n="0", i="0"), "argument --num-processes"),
    (["--coordinator", "localhost:1234"], "go together"),
    (["--processes", "0"], "argument --processes: 0 is invalid"),
    (["--processes", "-1"], "argument --processes"),
    (["--processes", "two"], "argument --processes: 'two' is not an integer"),
    (["--processes", "1000"], "--processes 1000 is more than the"),
    (["--processes", str(dist.usable_cores() + 1)], f"or --force to start {dist.usable_cores() + 1} workers"),
]


@pytest.fixture
def busy_port():
    """A port another program listens on."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield s.getsockname()[1]


def test_bad_addresses_counts_and_indices_are_one_line_and_exit_2(tmp_path, busy_port):
    """... and once each has exited, no process it started is left (among them process 0 refused
    for a coordinator port in use)."""
    cases = [([a.format(busy=busy_port) for a in args], want.format(busy=busy_port)) for args, want in BAD]
    marker = uuid.uuid4().hex

    def one(case):
        args, want = case
        p = _jflex(*SMALL, *args, cache="off", marker=marker)
        out, err = p.communicate(timeout=SAFETY_S)
        return args, want, p.returncode, out, err

    with ThreadPoolExecutor(4) as pool:           # each is an interpreter's start: four at a time
        results = list(pool.map(one, cases))
    wrong = [f"{' '.join(args)}: status {rc}, stderr {err[-600:]!r}" for args, want, rc, out, err in results
             if not (rc == 2 and len(_lines(err)) == 1 and _lines(err)[0].startswith("jflex: error: ")
                     and want in err and not out.strip())]
    assert not wrong, "\n".join(wrong)
    left = carrying("JFLEX_TEST_MARKER", marker)
    assert not left, "processes left behind by refused runs:\n" + "\n".join(left)


@pytest.mark.parametrize("address, want", [
    ("node0:12355", ("node0", 12355)), ("[::1]:1", ("::1", 1)), ("10.0.0.2:65535", ("10.0.0.2", 65535)),
])
def test_good_addresses(address, want):
    assert dist.parse_address(address) == want


@pytest.mark.parametrize("address", ["", "foo", "host:", ":123", "a:b:c", "::1:1234", "[::1]", "[::1]:",
                                     "[::1]1234", "local host:1", "h:12 ", "h:+12", "h:1e3", "h:٣", "h:65536",
                                     "h:000000", "[]:1", "[h]:1", "[::1:1"])
def test_malformed_addresses(address):
    with pytest.raises(ValueError, match="--coordinator"):
        dist.parse_address(address)


def test_a_host_that_does_not_resolve_in_time_is_refused(monkeypatch):
    """A name service that never answers: refused after the timeout, not a hang."""
    import threading

    never = threading.Event()
    monkeypatch.setattr(socket, "getaddrinfo", lambda *a, **k: never.wait())
    try:
        with pytest.raises(ValueError, match=r"the host 'slow' did not resolve within 0.2 s"):
            dist.resolve("slow", 1234, "slow:1234", timeout=0.2)
    finally:
        never.set()


def test_processes_over_the_cores_need_force():
    n = dist.usable_cores()
    dist.check_processes(n)
    dist.check_processes(n + 1, force=True)
    with pytest.raises(ValueError, match=rf"--processes {n + 1} is more than the {n} core"):
        dist.check_processes(n + 1)


def test_a_free_port_passes_and_a_held_one_is_refused():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        s.listen()
        with pytest.raises(ValueError, match=f"port {port} is already in use"):
            dist.check_port_free(port, f"h:{port}")
    dist.check_port_free(dist.free_port(), "h:1")


# --- interrupting a launched sweep -------------------------------------------------------------

def _metrics(path) -> dict:
    return {k: np.asarray(v, dtype=float) for k, v in json.loads(Path(path).read_text())["metrics"].items()}


@pytest.fixture(scope="module")
def launched(tmp_path_factory):
    """A compilation cache for this module's sweeps and the metrics of the uninterrupted sweep
    over two processes (the reference of a resumed one)."""
    base = tmp_path_factory.mktemp("launcher")
    cache = base / "xla"
    p = _jflex(*SWEEP, "--processes", "2", "--json", str(base / "whole.json"), cache=cache)
    out, err = p.communicate(timeout=SAFETY_S)
    assert p.returncode == 0, err[-2000:]
    return cache, _metrics(base / "whole.json")


def _checkpoint(tmp_path: Path, what: str) -> Path:
    """An empty checkpoint folder whose name marks this test's processes in the process table."""
    ck = tmp_path / f"ck-{what}-{uuid.uuid4().hex[:12]}"
    ck.mkdir()
    return ck


def test_sigterm_ends_every_worker_in_one_line_and_resume_finishes(tmp_path, launched):
    """The Done-when of issue 28: ``kill -TERM`` of ``jflex sweep --processes 2`` mid-run is exit
    143 and one line, no process of the sweep is left, and ``--resume`` finishes to the very
    numbers of the uninterrupted run: exactly, since both are the same compiled chunk on the
    same two devices, and a saved chunk is its float64 arrays as computed."""
    cache, whole = launched
    ck = _checkpoint(tmp_path, "sigterm")
    saves = Saves(ck)
    try:
        p = _jflex(*SWEEP, "--processes", "2", "--checkpoint", str(ck), cache=cache)
        saves.wait_for("chunk_000000.npz", p)      # the first chunk is saved: the run is mid-way
    finally:
        saves.close()
    workers = workers_of(p.pid)
    assert len(workers) == 2 and all(t is not None for _, t in workers), workers
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=SAFETY_S)
    assert p.returncode == 128 + signal.SIGTERM, err[-2000:]
    lines = _lines(err)
    assert len(lines) == 1 and lines[0].startswith("jflex: interrupted by SIGTERM"), err[-2000:]
    assert "every worker stopped" in lines[0] and "--resume continues" in lines[0], lines
    assert all(ended(pid, t) for pid, t in workers), workers
    assert not running_with(ck.name)
    saved = sorted(c.name for c in ck.glob("chunk_*.npz"))
    assert 1 <= len(saved) < CHUNKS, saved                  # stopped part-way, the finished chunks kept
    assert not list(ck.glob(".*.tmp"))                       # no half-written chunk left

    p = _jflex(*SWEEP, "--processes", "2", "--checkpoint", str(ck), "--resume",
               "--json", str(tmp_path / "resumed.json"), cache=cache)
    out, err = p.communicate(timeout=SAFETY_S)
    assert p.returncode == 0, err[-2000:]
    resumed = _metrics(tmp_path / "resumed.json")
    assert resumed.keys() == whole.keys()
    for k in whole:
        assert np.array_equal(resumed[k], whole[k], equal_nan=True), k


def test_workers_end_with_a_killed_launcher(tmp_path, launched):
    """SIGKILL leaves the launcher no say: each worker's parent-death signal ends it."""
    cache, _ = launched
    ck = _checkpoint(tmp_path, "sigkill")
    saves = Saves(ck)
    try:
        p = _jflex(*SWEEP, "--processes", "2", "--checkpoint", str(ck), cache=cache)
        saves.wait_for("chunk_000000.npz", p)
    finally:
        saves.close()
    workers = workers_of(p.pid)
    assert len(workers) == 2, workers
    p.kill()
    p.communicate(timeout=SAFETY_S)
    for pid, _ in workers:
        wait_ended(pid)
    assert not running_with(ck.name)


def test_sigterm_reaches_a_worker_waiting_for_its_peers(tmp_path):
    """A hand-started worker waits for the others inside a C call; SIGTERM still ends it at once,
    in one line (the wait is in a thread). The test is the coordinator's listening port: the
    worker's connection to it says the worker is waiting."""
    with socket.socket() as coordinator:
        coordinator.bind(("127.0.0.1", 0))
        coordinator.listen()
        coordinator.settimeout(SAFETY_S)
        port = coordinator.getsockname()[1]
        p = _jflex(*SMALL, *_worker(f"127.0.0.1:{port}", n="2", i="1"), cache="off")
        try:
            conn, _ = coordinator.accept()
        except socket.timeout:
            p.kill()
            raise AssertionError(p.communicate()[1][-2000:]) from None
        with conn:
            p.send_signal(signal.SIGTERM)
            out, err = p.communicate(timeout=SAFETY_S)
    assert p.returncode == 128 + signal.SIGTERM, err[-2000:]
    assert _lines(err) == ["jflex: interrupted by SIGTERM"], err[-2000:]


def test_sigterm_ends_a_hand_started_worker_mid_run(tmp_path):
    """After ``jax.distributed.initialize`` SIGTERM is still the CLI's (JAX's preemption service
    would catch it, and the sweep would run to its end): 143, one line, the chunks kept."""
    ck = _checkpoint(tmp_path, "worker")
    saves = Saves(ck)
    try:
        p = _jflex(*SWEEP, "--checkpoint", str(ck), *_worker(f"localhost:{dist.free_port()}", n="1", i="0"),
                   cache=tmp_path / "xla")
        saves.wait_for("chunk_000000.npz", p)
    finally:
        saves.close()
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=SAFETY_S)
    assert p.returncode == 128 + signal.SIGTERM, err[-2000:]
    lines = _lines(err)
    assert len(lines) == 1 and lines[0].startswith("jflex: interrupted by SIGTERM at chunk "), err[-2000:]
    assert 1 <= len(list(ck.glob("chunk_*.npz"))) < CHUNKS


def test_a_worker_without_its_launcher_ends_at_once():
    """The launcher gone before the worker asked for its parent-death signal: the worker sees
    another parent and ends (status PEER_LOST) instead of running on alone."""
    env = dict(os.environ, **{dist.LAUNCHER_PID: "1" if os.getpid() != 1 else "2"})
    code = "from jflex.runs import _distributed as d; d.die_with_launcher(); print('ran on')"
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=SAFETY_S)
    assert r.returncode == dist.PEER_LOST and "ran on" not in r.stdout, r
    env[dist.LAUNCHER_PID] = str(os.getpid())                 # its launcher is this test: it runs on
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=SAFETY_S)
    assert r.returncode == 0 and "ran on" in r.stdout, r
