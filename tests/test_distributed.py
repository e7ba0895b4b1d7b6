"""A sweep over two processes (``jax.distributed`` on this machine, Gloo CPU collectives)
equals the one-process sweep (to 1e-12 on the same per-device batch, to BATCHED_RTOL on
another); when a worker is killed the run stops with one line and ``--resume`` finishes it, to
the same numbers. The commands are the README's."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np

from jflex.cli import main

from _processes import Saves, workers_of, xla_cache
from _tolerances import BATCHED_RTOL

ARGS = ["--samples", "48", "--chunk", "2", "--seed", "5", "--vary", "plant.cart_mass=0.8:1.2",
        "--vary", "plant.joint_stiffness[1]=400:600", "--set", "simulation.t_final=2.0", "--no-progress"]


def _jflex(*argv, **kw):
    """``jflex ARGV`` as a user runs it (the console script's devices: one per core)."""
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env["JFLEX_CACHE_DIR"] = xla_cache(CACHE["dir"])      # this test's own compilation cache
    return subprocess.Popen([sys.executable, "-m", "jflex.cli", *argv], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


CACHE = {"dir": "off"}


def _metrics(path):
    return {k: np.asarray(v, dtype=float) for k, v in json.loads(Path(path).read_text())["metrics"].items()}


def _same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_allclose(b[k], a[k], rtol=1e-12, atol=1e-300, err_msg=k)


def test_two_processes_equal_one_and_a_killed_worker_resumes(tmp_path, monkeypatch):
    """One process (two single-threaded devices, as ``jflex sweep`` runs on two cores) and two
    processes of one device each: the same per-device batch, so the same compiled step. (With
    another per-device batch XLA vectorises differently: x_max then differs by up to 3e-12.)"""
    monkeypatch.setitem(CACHE, "dir", str(tmp_path / "xla"))   # the resumed workers load what the killed ones compiled
    p = _jflex("sweep", *ARGS, "--json", str(tmp_path / "one.json"))
    assert p.communicate(timeout=300) and p.returncode == 0
    one = _metrics(tmp_path / "one.json")
    assert json.loads((tmp_path / "one.json").read_text())["devices"] == 2
    # sharded over the two devices against unsharded (this process has one device): the batch
    # per device differs (1 and 2), and XLA's vectorisation with it, by up to 3e-12 in x_max
    assert main(["sweep", *ARGS, "--json", str(tmp_path / "unsharded.json")]) == 0
    unsharded = _metrics(tmp_path / "unsharded.json")
    for k in one:
        np.testing.assert_allclose(one[k], unsharded[k], rtol=BATCHED_RTOL, atol=1e-300, err_msg=k)

    ck = tmp_path / "ck"
    ck.mkdir()
    saves = Saves(ck)                                  # the first chunk's save (inotify), not a poll
    try:
        p = _jflex("sweep", *ARGS, "--processes", "2", "--checkpoint", str(ck))
        saves.wait_for("chunk_000000.npz", p)
    finally:
        saves.close()
    workers = [pid for pid, _ in workers_of(p.pid)]
    os.kill(workers[1], signal.SIGKILL)                # worker 1 of the two dies mid-run
    out, err = p.communicate(timeout=120)
    lines = [line for line in err.splitlines() if line.strip()]
    assert p.returncode == 1 and len(lines) == 1, err[-2000:]
    assert "sweep worker 1 of 2 ended (signal 9)" in lines[0] and "--resume continues" in lines[0], lines
    done = sorted(ck.glob("chunk_*.npz"))
    assert 1 <= len(done) < 24                         # stopped part-way, the finished chunks kept

    p = _jflex("sweep", *ARGS, "--processes", "2", "--checkpoint", str(ck), "--resume",
               "--json", str(tmp_path / "resumed.json"))
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err[-2000:]
    # process 0's report alone: Gloo's own '[Gloo] Rank 0 is connected to 1 peer ranks' line
    # (C++ stdout, at the first collective) does not reach the user
    assert out.startswith("sweep: 48 samples") and "Gloo" not in out and not err.strip(), (out, err)
    # every chunk of it computed by the two processes: the saved ones and the rest
    res = json.loads((tmp_path / "resumed.json").read_text())
    assert res["processes"] == 2 and res["devices"] == 2    # one device each, the batch split over both
    _same(one, _metrics(tmp_path / "resumed.json"))
