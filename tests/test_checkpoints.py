"""Checkpoints that cannot be mixed up, interrupts and failed writes: a truncated, garbled,
edited or stale sweep chunk or tune state is refused in one line naming the file; a second
writer is refused at the start and the first loses nothing; a resume under another device count
or a changed input file is refused; a failed write leaves the old file whole; Ctrl-C is one
line, exit 130, with the checkpoint intact; an all-diverged sweep still plots and reports."""

import json
import os
import shutil
import signal
import subprocess
import sys
import zipfile

import jax
import numpy as np
import pytest

import jflex
from jflex.runs import _sweep
from jflex.io._checkpoint_files import folder_kind
from jflex.cli import main

T = ["simulation.t_final=0.2"]
VARY = ["plant.cart_mass=0.8:1.2"]


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A finished 6-sample sweep (chunks of 2) in a checkpoint folder, and its parts."""
    d = tmp_path_factory.mktemp("ck") / "run"
    cfg = jflex.resolve_config(sets=T)
    varies = _sweep.parse_varies(VARY, jflex.plant_from_config(cfg))
    values = _sweep.draw(varies, samples=6, seed=3)
    s = _sweep.setup(cfg, varies, "two_mode", chunk=2)
    metrics, _ = _sweep.run(s, values, checkpoint=d, progress=False)
    return cfg, varies, values, s, metrics, d


def _copy(saved, tmp_path):
    d = tmp_path / "copy"
    shutil.copytree(saved[-1], d)
    return d


def _resume(saved, d, s=None, values=None):
    _, _, v, s0, _, _ = saved
    return _sweep.run(s or s0, v if values is None else values, checkpoint=d, resume=True, progress=False)


def _edit(path, key, change):
    """Rewrite one array of an npz (a valid file, the stored checksum kept)."""
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays[key] = change(arrays[key])
    np.savez(path, **arrays)


CORRUPTIONS = {
    "truncated": lambda p: p.write_bytes(p.read_bytes()[: p.stat().st_size // 2]),
    "empty": lambda p: p.write_bytes(b""),
    "garbage": lambda p: p.write_bytes(os.urandom(3000)),
    "edited": lambda p: _edit(p, "u_max", lambda a: a * 1.01),
    "no checksum": lambda p: np.savez(p, **{k: v for k, v in np.load(p).items() if k != "checksum"}),
}


@pytest.mark.parametrize("how", list(CORRUPTIONS))
def test_a_corrupt_chunk_is_refused_naming_it(saved, tmp_path, how):
    d = _copy(saved, tmp_path)
    bad = d / "chunk_000001.npz"
    CORRUPTIONS[how](bad)
    with pytest.raises(ValueError) as e:
        _resume(saved, d)
    msg = str(e.value)
    assert str(bad) in msg and "\n" not in msg, msg


def test_an_intact_folder_resumes_to_the_same_numbers(saved, tmp_path):
    d = _copy(saved, tmp_path)
    metrics, _ = _resume(saved, d)
    for k in saved[4]:
        np.testing.assert_array_equal(metrics[k], saved[4][k])


def test_stale_chunks_are_refused(saved, tmp_path, monkeypatch):
    cfg, varies, values, s, _, _ = saved
    d = _copy(saved, tmp_path)
    other = _sweep.setup(jflex.resolve_config(sets=T + ["plant.gravity=9.81"]), varies, "two_mode", chunk=2)
    with pytest.raises(ValueError, match="belongs to a different sweep"):
        _resume(saved, d, s=other)
    with pytest.raises(ValueError, match="belongs to a different sweep"):      # another sample plan
        _resume(saved, d, values=_sweep.draw(varies, samples=6, seed=4))
    # the same sweep under another device count (or jflex version) is another sweep
    ident = jflex.internal.run_identity()
    monkeypatch.setattr(_sweep, "run_identity", lambda: {**ident, "devices": ident["devices"] + 2})
    with pytest.raises(ValueError, match="device count"):
        _resume(saved, d, s=_sweep.setup(cfg, varies, "two_mode", chunk=2))


def test_a_changed_shaper_file_is_another_sweep(tmp_path):
    cfg = jflex.resolve_config(sets=T)
    varies = _sweep.parse_varies(VARY, jflex.plant_from_config(cfg))
    values = _sweep.draw(varies, samples=2, seed=0)
    f = tmp_path / "s.json"
    f.write_text(json.dumps({"amplitudes": [0.5, 0.5], "times": [0.0, 0.1]}))
    _sweep.run(_sweep.setup(cfg, varies, str(f), chunk=2), values, checkpoint=tmp_path / "ck", progress=False)
    f.write_text(json.dumps({"amplitudes": [0.5, 0.5], "times": [0.0, 0.11]}))
    with pytest.raises(ValueError, match="different sweep"):
        _sweep.run(_sweep.setup(cfg, varies, str(f), chunk=2), values, checkpoint=tmp_path / "ck",
                   resume=True, progress=False)


_HOLD = """
import sys, jflex
with jflex.internal.folder_lock(sys.argv[1], "sweep"):
    print("locked", flush=True)
    sys.stdin.read()        # held until the test closes stdin or kills it: no timer to outrun
"""


def test_a_second_writer_is_refused_at_the_start(saved, tmp_path, capsys):
    d = _copy(saved, tmp_path)
    before = {p.name: p.read_bytes() for p in d.glob("chunk_*.npz")}
    holder = subprocess.Popen([sys.executable, "-c", _HOLD, str(d)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        argv = ["sweep", "--samples", "6", "--seed", "3", "--chunk", "2", "--vary", VARY[0], "--no-progress",
                "--checkpoint", str(d), "--resume", "--set", T[0]]
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "in use by another sweep" in err[0] and str(d) in err[0], err
    finally:
        holder.kill()
        holder.wait()
    assert {p.name: p.read_bytes() for p in d.glob("chunk_*.npz")} == before      # nothing lost
    # the holder is gone (killed: no stale lock), so the same resume now runs
    assert main(argv) == 0


def test_a_failed_write_leaves_the_old_file_whole(tmp_path):
    out = tmp_path / "out.npz"
    np.savez(out, a=np.arange(3))
    old = out.read_bytes()
    with pytest.raises(OSError):
        with jflex.internal.atomic_file(out) as fh:
            fh.write(b"partial")
            raise OSError(28, "No space left on device")       # as a full disk would
    assert out.read_bytes() == old and sorted(p.name for p in tmp_path.iterdir()) == ["out.npz"]


def _tune_state(tmp_path, fingerprint="f1"):
    """A tune checkpoint of a small state (the loader is the real one; no rollout needed)."""
    from tuning import _checkpoint

    state = {"a": jax.numpy.arange(3.0), "b": jax.numpy.ones((2, 2))}
    _checkpoint.save(tmp_path, 2, state, {"objective": [1.0, 0.5]}, fingerprint)
    return _checkpoint, state, tmp_path / _checkpoint.FILE


@pytest.mark.parametrize("how", list(CORRUPTIONS)[:3] + ["edited leaf", "stale", "misshapen"])
def test_a_corrupt_or_stale_tune_state_is_refused_naming_it(tmp_path, how):
    ck, state, path = _tune_state(tmp_path)
    template = state
    if how == "edited leaf":
        _edit(path, "leaf_0", lambda a: a + 1)
    elif how == "misshapen":
        template = {"a": jax.numpy.arange(4.0), "b": jax.numpy.ones((2, 2))}
    elif how != "stale":
        CORRUPTIONS[how](path)
    with pytest.raises(ValueError) as e:
        ck.load(tmp_path, template, "f1" if how != "stale" else "f2")
    assert str(path) in str(e.value) and "\n" not in str(e.value), str(e.value)
    step, loaded, history = (None, None, None)
    if how == "stale":
        step, loaded, history = ck.load(tmp_path, template, "f1")      # its own run still loads it
        assert step == 2 and history == {"objective": [1.0, 0.5]}


def test_tune_on_a_used_checkpoint_folder_needs_resume(tmp_path, capsys):
    _tune_state(tmp_path)
    assert main(["tune", "--checkpoint", str(tmp_path), "--set", "tuning.steps=1", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "already holds a tuning checkpoint" in err[0] and "--resume" in err[0], err
    assert main(["tune", "--checkpoint", str(tmp_path), "--resume", "--set", "tuning.steps=1", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "different tuning run" in err[0] and "state.npz" in err[0], err


def _one_refusal(capsys, argv, says):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err


def test_a_sweep_folder_is_refused_to_tune(saved, tmp_path, capsys):
    d = _copy(saved, tmp_path)                  # a sweep's chunks and its .kind marker
    before = {p.name: p.read_bytes() for p in d.iterdir() if p.name != ".lock"}
    says = f"the checkpoint folder '{d}' holds a sweep's checkpoint, not a tuning run's"
    argv = ["tune", "--checkpoint", str(d), "--set", "tuning.steps=1", "--no-progress"]
    _one_refusal(capsys, argv + ["--resume"], says)
    _one_refusal(capsys, argv, says)            # nor is a fresh run mixed into it
    (d / ".kind").unlink()                      # a folder from before the marker: told by its chunks
    _one_refusal(capsys, argv + ["--resume"], says)
    before.pop(".kind")
    assert {p.name: p.read_bytes() for p in d.iterdir() if p.name != ".lock"} == before    # nothing written


@pytest.mark.parametrize("marked", [True, False])
def test_a_tune_folder_is_refused_to_sweep(marked, tmp_path, capsys):
    d = tmp_path / "tune"
    d.mkdir()
    _tune_state(d)
    if marked:
        (d / ".kind").write_text("tuning run\n")
    says = f"the checkpoint folder '{d}' holds a tuning run's checkpoint, not a sweep's"
    argv = ["sweep", "--samples", "2", "--chunk", "2", "--vary", VARY[0], "--no-progress",
            "--checkpoint", str(d), "--set", T[0]]
    _one_refusal(capsys, argv + ["--resume"], says)
    _one_refusal(capsys, argv, says)
    assert not list(d.glob("chunk_*")) and folder_kind(d) == "tuning run"


def test_ctrl_c_is_one_line_exit_130_and_the_checkpoint_resumes(saved, tmp_path, capsys, monkeypatch):
    """SIGINT, as the terminal sends it, once the first chunk is on disk: sent from the sweep's
    own after-chunk hook, so it arrives at that point of the run and nowhere else."""
    d = tmp_path / "ck"
    argv = ["sweep", "--samples", "8", "--seed", "3", "--chunk", "2", "--vary", VARY[0], "--no-progress",
            "--checkpoint", str(d), "--set", T[0]]
    real_run = jflex.runs._sweep.run

    def run_interrupted_after_the_first_chunk(*a, **k):
        return real_run(*a, **k, on_chunk=lambda i: os.kill(os.getpid(), signal.SIGINT) if i == 0 else None)

    monkeypatch.setattr(jflex.runs._sweep, "run", run_interrupted_after_the_first_chunk)
    assert main(argv) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"jflex: interrupted by SIGINT at chunk 2 of 4: chunks 1–1 are saved in '{d}'; --resume continues"]
    saved_chunks = sorted(d.glob("chunk_*.npz"))
    assert [p.name for p in saved_chunks] == ["chunk_000000.npz"] and zipfile.is_zipfile(saved_chunks[0])
    assert not list(d.glob(".*.tmp"))
    monkeypatch.setattr(jflex.runs._sweep, "run", real_run)
    assert main(argv + ["--resume", "--json", str(tmp_path / "r.json")]) == 0
    assert json.loads((tmp_path / "r.json").read_text())["samples"] == 8


def test_sigterm_and_sighup_end_a_sweep_with_128_plus_n(tmp_path, capsys, monkeypatch):
    """SIGTERM and SIGHUP, from the same hook: one line naming the signal, 128 + n, and the
    chunk finished before it kept."""
    real_run = jflex.runs._sweep.run
    for sig in (signal.SIGTERM, signal.SIGHUP):
        d = tmp_path / sig.name
        argv = ["sweep", "--samples", "4", "--chunk", "2", "--vary", VARY[0], "--no-progress",
                "--checkpoint", str(d), "--set", T[0]]
        monkeypatch.setattr(jflex.runs._sweep, "run", lambda *a, s=sig, **k: real_run(
            *a, **k, on_chunk=lambda i: os.kill(os.getpid(), s)))
        assert main(argv) == 128 + sig
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"jflex: interrupted by {sig.name} at chunk 2 of 2"), err
        assert [p.name for p in d.glob("chunk_*.npz")] == ["chunk_000000.npz"]


def test_an_all_diverged_sweep_plots_and_reports(tmp_path, capsys):
    plot = tmp_path / "p.png"
    argv = ["sweep", "--samples", "3", "--vary", VARY[0], "--no-progress", "--set", T[0],
            "--set", "simulation.bound=1e-3", "--plot", str(plot), "--json", str(tmp_path / "s.json")]
    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jflex: 3 of 3 samples diverged"), err
    assert plot.stat().st_size > 1000
    res = json.loads((tmp_path / "s.json").read_text())         # strict JSON: no NaN literals
    assert res["summary"]["diverged"] == 3 and res["summary"]["metrics"] == {}


def test_tune_reports_a_divergence_in_one_line_each(capsys):
    """What `jflex tune` prints when its start, its result or robust-batch members diverge."""
    from types import SimpleNamespace

    from tuning.cli import _report_divergence

    ok = {"diverged": False, "t_diverged": float("nan")}
    res = SimpleNamespace(before=ok, after={"diverged": True, "t_diverged": 1.25},
                          robust_before=None, robust_after={"diverged": 3, "samples": 16})
    _report_divergence(res, "two_mode")
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["jflex: the tuned two_mode rollout diverged at t = 1.2500 s",
                   "jflex: 3 of the 16 robust-batch rollouts of the tuned design diverged"]
    _report_divergence(SimpleNamespace(before=ok, after=ok, robust_before=None, robust_after=None), "two_mode")
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("how", [h for h in CORRUPTIONS if h != "edited"])
def test_a_corrupt_checkpoint_file_leaves_no_file_open(tmp_path, how):
    """Every refusal of `load_checked` (sweep chunks and tuning checkpoints alike) closes the file
    it opened: no ``ResourceWarning: unclosed file`` beside the one line."""
    import gc
    import warnings

    from jflex.io._checkpoint_files import load_checked, save_checked

    p = tmp_path / "state.npz"
    save_checked(p, theta=np.arange(3000.0), step=np.asarray(7))
    CORRUPTIONS[how](p)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        with pytest.raises(ValueError, match="state.npz"):
            load_checked(p)
        gc.collect()
    assert not [w for w in seen if issubclass(w.category, ResourceWarning)], [str(w.message) for w in seen]
