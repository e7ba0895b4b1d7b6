"""Hostile input to ``jflex identify`` and ``jflex excite``, table-driven: every case is refused
with exit status 2 and one line on stderr (``jflex: error: …``) that names the file, the line or
the column, the flag or the key, before any fit starts, with nothing written (``--json``,
``--write-config`` and ``--plot`` are given in every identify case, ``--json`` and ``--out`` in
every excite case) and the folder unchanged. Each case runs in-process (`jflex.cli.main`) in a
fresh folder holding the records it names, in a worker thread with a timeout (a FIFO must not
block). Then one end-to-end run: a record made by ``jflex excite``, its stiffnesses fitted back
by ``jflex identify``."""

from __future__ import annotations

import functools
import json
import os
import threading
from typing import Callable, NamedTuple

import numpy as np
import pytest

import jflex
from jflex.cli import main
from tuning import _identification

N, DT = 3000, 1e-3        # the base record: 3 s at 1 kHz, longer than the 1.07 s slowest period
TIMEOUT = 30.0            # s, for one refused case (the first pays JAX's compilation)
WRITTEN = ("out.json", "out.toml", "out.png")
OUTS = ["--json", "out.json", "--write-config", "out.toml", "--plot", "out.png"]
FIT = ["--fit", "plant.joint_stiffness[0]"]


# ---------------------------------------------------------------- records, as CSV text

def table(n: int = N, dt: float = DT, columns=("time", "u", "x")) -> list[list[str]]:
    """The header and ``n`` rows of a record sampled every ``dt``: u a 3 Hz sine (N), x a
    1.5 Hz sine of 1 mm, θ a small sine; every value as text, so a case can edit one field."""
    return [list(row) for row in _table(n, dt, tuple(columns))]


@functools.lru_cache(maxsize=None)
def _table(n: int, dt: float, columns: tuple) -> tuple:
    t = np.arange(n) * dt
    values = {"time": t, "u": 2.0 * np.sin(2 * np.pi * 3.0 * t), "x": 1e-3 * np.sin(2 * np.pi * 1.5 * t),
              "theta1": 1e-3 * np.sin(2 * np.pi * 6.0 * t),
              "theta3": 1e-3 * np.sin(2 * np.pi * 6.0 * t), "cart_pos": 1e-3 * np.sin(2 * np.pi * 1.5 * t)}
    return (columns,) + tuple(tuple(repr(float(values[c][k])) for c in columns) for k in range(n))


def write_csv(path, rows, comments: str = "") -> None:
    path.write_text(comments + "\n".join(",".join(r) for r in rows) + "\n")


def data(row: int) -> int:
    """The list index in `table` of data row ``row`` (0-based): the header is index 0."""
    return row + 1


Build = Callable[[object], list]      # folder -> the record arguments (written into the folder)


def base(name: str = "rec.csv", **kw) -> Build:
    def build(d):
        write_csv(d / name, table(**kw))
        return [name]
    return build


def edited(edit: Callable[[list], None], comments: str = "", **kw) -> Build:
    """The base record with ``edit(rows)`` applied (rows as `table` gives them)."""
    def build(d):
        rows = table(**kw)
        edit(rows)
        write_csv(d / "rec.csv", rows, comments)
        return ["rec.csv"]
    return build


def field(row: int, column: str, text: str) -> Build:
    """The base record with the field of data row ``row`` in ``column`` replaced by ``text``."""
    def edit(rows):
        rows[data(row)][rows[0].index(column)] = text
    return edited(edit)


def repeat_time(row: int, comments: str = "") -> Build:
    def edit(rows):
        rows[data(row)][0] = rows[data(row - 1)][0]
    return edited(edit, comments)


def backwards_time(row: int) -> Build:
    def edit(rows):
        rows[data(row)][0] = repr(float(rows[data(row - 1)][0]) - 0.5 * DT)
    return edited(edit)


def gap(row: int) -> Build:
    """One time step of 2 ms (into data row ``row``) in a 1 ms record."""
    def edit(rows):
        for r in rows[data(row):]:
            r[0] = repr(float(r[0]) + DT)
    return edited(edit)


def short_row(row: int) -> Build:
    def edit(rows):
        rows[data(row)].pop()
    return edited(edit)


def text(content, name: str = "rec.csv") -> Build:
    def build(d):
        (d / name).write_bytes(content if isinstance(content, bytes) else content.encode())
        return [name]
    return build


def folder(d):
    (d / "rec.csv").mkdir()
    return ["rec.csv"]


def missing(d):
    return ["rec.csv"]


def fifo(d):
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this system")
    os.mkfifo(d / "rec.csv")
    return ["rec.csv"]


def both(first: Build, second: Callable) -> Build:
    def build(d):
        return first(d) + second(d)
    return build


def second_with(edit: Callable[[list], None], **kw):
    def build(d):
        rows = table(**kw)
        edit(rows)
        write_csv(d / "rec2.csv", rows)
        return ["rec2.csv"]
    return build


def nan_in_u(rows):
    rows[data(10)][1] = "nan"


# ---------------------------------------------------------------- the identify cases

class FitStarted(AssertionError):
    """The bad input got as far as a fit (the frequency-domain start or the output-error fit)."""


class Case(NamedTuple):
    id: str
    records: Build
    argv: list            # after the records and OUTS (so a case's --json wins)
    names: tuple          # what the one line must contain


SIX_FITS = ["--fit", "plant.cart_mass", "--fit", "plant.gravity", "--fit", "plant.link_masses[0]",
            "--fit", "plant.link_masses[1]", "--fit", "plant.link_lengths[0]", "--fit", "plant.joint_stiffness[0]"]

DATA = [
    # time: data row r is on line r + 2 (the header is line 1)
    Case("time-repeated", repeat_time(1000), FIT, ("'rec.csv'", "line 1002", "does not increase")),
    Case("time-repeated-after-comments", repeat_time(1000, "# a rig log\n\n# u in N\n"), FIT,
         ("'rec.csv'", "line 1005", "does not increase")),
    Case("time-backwards", backwards_time(700), FIT, ("'rec.csv'", "line 702", "does not increase")),
    Case("time-step-2ms", gap(1500), FIT, ("'rec.csv'", "line 1502", "uniformly sampled")),
    Case("time-nan", field(400, "time", "nan"), FIT, ("'rec.csv'", "line 402", "'time'", "finite")),
    # values
    Case("u-nan", field(1234, "u", "nan"), FIT, ("'rec.csv'", "line 1236", "'u'", "finite")),
    Case("u-inf", field(1234, "u", "inf"), FIT, ("'rec.csv'", "line 1236", "'u'", "finite")),
    Case("u-minus-inf", field(1234, "u", "-inf"), FIT, ("'rec.csv'", "line 1236", "'u'", "finite")),
    Case("u-1e400", field(1234, "u", "1e400"), FIT, ("'rec.csv'", "line 1236", "'u'", "finite")),
    Case("u-text", field(1234, "u", "abc"), FIT, ("'rec.csv'", "line 1236", "'abc'", "'u'", "not a number")),
    Case("u-blank", field(1234, "u", ""), FIT, ("'rec.csv'", "line 1236", "'u'", "not a number")),
    Case("x-nan", field(2999, "x", "NaN"), FIT, ("'rec.csv'", "line 3001", "'x'", "finite")),
    Case("x-inf", field(0, "x", "Infinity"), FIT, ("'rec.csv'", "line 2", "'x'", "finite")),
    Case("x-text", field(1234, "x", "0.1m"), FIT, ("'rec.csv'", "line 1236", "'0.1m'", "'x'", "not a number")),
    Case("row-short", short_row(1234), FIT, ("'rec.csv'", "line 1236", "2 fields", "header has 3")),
    Case("u-python-underscores", field(1234, "u", "1_000"), FIT, ("'rec.csv'", "line 1236", "'1_000'", "not a number")),
    Case("u-1e308", field(1234, "u", "1e308"), FIT, ("'rec.csv'", "line 1236", "'u'", "beyond")),
    Case("x-1e308", field(12, "x", "1e308"), FIT, ("'rec.csv'", "line 14", "'x'", "beyond")),
    Case("all-zero", edited(lambda rows: [r.__setitem__(slice(1, 3), ["0", "0"]) for r in rows[1:]]), FIT,
         ("'rec.csv'", "no excitation")),
    # columns
    Case("no-x", base(columns=("time", "u")), FIT, ("'rec.csv'", "no column 'x'")),
    Case("no-u", base(columns=("time", "x")), FIT, ("'rec.csv'", "no column 'u'")),
    Case("no-time", base(columns=("u", "x")), FIT, ("'rec.csv'", "no column 'time'")),
    Case("header-twice", base(columns=("time", "u", "x", "x")), FIT, ("'rec.csv'", "line 1", "'x'", "twice")),
    Case("theta3-on-2-links", base(columns=("time", "u", "x", "theta3")), FIT,
         ("'rec.csv'", "'theta3'", "2 links")),
    # the file itself
    Case("empty", text(""), FIT, ("'rec.csv'", "is empty")),
    Case("blank", text("  \n\n \r\n"), FIT, ("'rec.csv'", "is empty")),
    Case("comments-only", text("# nothing recorded\n"), FIT, ("'rec.csv'", "no header line")),
    Case("header-only", text("time,u,x\n"), FIT, ("'rec.csv'", "line 1", "no data rows")),
    Case("one-row", text("time,u,x\n0,0,0\n"), FIT, ("'rec.csv'", "1 data row", "at least 2")),
    Case("latin-1", text("# caf\xe9\ntime,u,x\n0,0,0\n".encode("latin-1")), FIT, ("'rec.csv'", "UTF-8")),
    Case("folder", folder, FIT, ("'rec.csv'", "folder")),
    Case("missing", missing, FIT, ("'rec.csv'", "cannot be read")),
    Case("fifo", fifo, FIT, ("'rec.csv'", "FIFO")),
    # too little data (the period check comes first: 5 rows at 1 kHz last 4 ms)
    Case("5-rows-6-fits", base(n=5), SIX_FITS, ("'rec.csv'", "shorter than one period")),
    Case("3-samples-6-fits", base(n=3, dt=0.6), SIX_FITS, ("rec.csv", "3 output samples", "6 parameters")),
    Case("shorter-than-a-period", base(n=500), FIT, ("'rec.csv'", "lasts 0.499 s", "shorter than one period")),
    # two records
    Case("two-sample-periods", both(base(), second_with(lambda rows: None, dt=2 * DT)), FIT,
         ("'rec2.csv'", "'rec.csv'", "0.002 s", "0.001 s", "sample period")),
    Case("second-record-nan", both(base(), second_with(nan_in_u)), FIT, ("'rec2.csv'", "line 12", "'u'")),
    Case("record-twice", both(base(), lambda d: ["rec.csv"]), FIT, ("'rec.csv'", "given twice")),
    Case("record-twice-by-another-path", both(base(), lambda d: ["./rec.csv"]), FIT, ("'./rec.csv'", "given twice")),
    Case("validate-a-fitted-record", base(), FIT + ["--validate", "rec.csv"], ("--validate 'rec.csv'", "held-out")),
    Case("validate-missing", base(), FIT + ["--validate", "nothing.csv"], ("'nothing.csv'",)),
    Case("validate-bad-field", both(base(), second_with(nan_in_u)), ["--validate", "rec2.csv"] + FIT,
         ("'rec2.csv'", "line 12", "'u'")),
]

FITS = [
    Case("fit-none", base(), [], ("--fit",)),
    Case("fit-unknown", base(), ["--fit", "plant.spring"], ("plant.spring", "unknown plant key 'spring'")),
    Case("fit-no-prefix", base(), ["--fit", "joint_stiffness[0]"], ("joint_stiffness[0]", "malformed")),
    Case("fit-not-plant", base(), ["--fit", "lqr.R"], ("lqr.R", "malformed")),
    Case("fit-negative-index", base(), ["--fit", "plant.joint_stiffness[-1]"],
         ("plant.joint_stiffness[-1]", "malformed")),
    Case("fit-index-2", base(), ["--fit", "plant.joint_stiffness[2]"], ("plant.joint_stiffness[2]", "out of range")),
    Case("fit-index-on-scalar", base(), ["--fit", "plant.cart_mass[0]"], ("plant.cart_mass[0]", "scalar")),
    Case("fit-no-index", base(), ["--fit", "plant.joint_stiffness"], ("plant.joint_stiffness", "2 elements")),
    Case("fit-twice", base(), FIT + FIT, ("plant.joint_stiffness[0]", "twice")),
    Case("fit-twice-with-start", base(), FIT + ["--fit", "plant.joint_stiffness[0]=6"],
         ("plant.joint_stiffness[0]", "twice")),
    Case("fit-start-negative", base(), ["--fit", "plant.cart_coulomb=-1"], ("plant.cart_coulomb=-1", "positive")),
    Case("fit-start-zero", base(), ["--fit", "plant.cart_coulomb=0"], ("plant.cart_coulomb=0", "positive")),
    Case("fit-start-nan", base(), ["--fit", "plant.cart_coulomb=nan"], ("plant.cart_coulomb=nan", "positive")),
    Case("fit-start-inf", base(), ["--fit", "plant.cart_mass=inf"], ("plant.cart_mass=inf", "positive")),
    Case("fit-start-text", base(), ["--fit", "plant.cart_coulomb=abc"],
         ("plant.cart_coulomb=abc", "'abc'", "not a number")),
    Case("fit-good-then-bad", base(), FIT + ["--fit", "plant.spring=3"], ("plant.spring",)),
    Case("bounds-reversed", base(), ["--fit", "plant.joint_stiffness[0]=5:6:4"], ("=5:6:4", "LOW 6", "below HIGH 4")),
    Case("bounds-equal", base(), ["--fit", "plant.joint_stiffness[0]=5:5:5"], ("=5:5:5", "below HIGH")),
    Case("bounds-start-outside", base(), ["--fit", "plant.joint_stiffness[0]=7:4:6"], ("=7:4:6", "start 7", "outside")),
    Case("bounds-default-start-outside", base(), ["--fit", "plant.joint_stiffness[0]=:6:8"],
         ("=:6:8", "start 5", "outside")),
    Case("bounds-low-zero", base(), ["--fit", "plant.cart_coulomb=0.1:0:1"], ("LOW", "positive", "logarithm")),
    Case("bounds-low-negative", base(), ["--fit", "plant.cart_coulomb=0.1:-1:1"], ("LOW", "positive")),
    Case("bounds-high-inf", base(), ["--fit", "plant.cart_coulomb=0.1:0.01:inf"], ("HIGH", "positive finite")),
    Case("bounds-one-number", base(), ["--fit", "plant.cart_coulomb=0.1:0.01"], ("malformed", "START:LOW:HIGH")),
    Case("bounds-text", base(), ["--fit", "plant.cart_coulomb=0.1:a:1"], ("LOW 'a'", "not a number")),
]

COLUMNS = [
    Case("columns-malformed", base(), FIT + ["--columns", "x"], ("--columns 'x'", "malformed")),
    Case("columns-no-header", base(), FIT + ["--columns", "x="], ("--columns 'x='", "malformed")),
    Case("columns-absent-header", base(), FIT + ["--columns", "x=cart_pos"], ("'rec.csv'", "'cart_pos'")),
    Case("columns-unknown-name", base(), FIT + ["--columns", "y=x"], ("--columns y=x", "'y'")),
    Case("columns-theta3", base(), FIT + ["--columns", "theta3=x"], ("--columns theta3=x", "2 links")),
    Case("columns-name-twice", base(columns=("time", "u", "cart_pos")),
         FIT + ["--columns", "x=cart_pos", "--columns", "x=pos"], ("--columns", "'x' twice")),
]

NOISE = [
    Case("noise-not-recorded", base(), FIT + ["--noise", "theta1=1e-5"],
         ("theta1=1e-5", "not a recorded output")),
    Case("noise-malformed", base(), FIT + ["--noise", "x"], ("--noise 'x'", "malformed")),
    Case("noise-zero", base(), FIT + ["--noise", "x=0"], ("--noise 'x=0'", "positive")),
    Case("noise-negative", base(), FIT + ["--noise", "x=-1e-5"], ("--noise 'x=-1e-5'", "positive")),
]

FLAGS = [
    Case("initial-bogus", base(), FIT + ["--initial", "bogus"], ("--initial", "bogus")),
    Case("segment-text", base(), FIT + ["--segment", "abc"], ("--segment", "abc")),
    Case("no-records", lambda d: [], FIT, ("DATA.csv",)),
    Case("set-bad-plant", base(), FIT + ["--set", "plant.cart_mass=-1"], ("plant.cart_mass",)),
    Case("json-a-folder", both(base(), lambda d: (d / "sub").mkdir() or []), FIT + ["--json", "sub"],
         ("--json 'sub'", "folder")),
    Case("cr-line-ends", text("time,u,x\r0,0,0\r0.001,1,1\r0.002,2,2\r"), FIT, ("'rec.csv'",)),
    Case("segment-negative", base(), FIT + ["--segment", "-1"], ("--segment",)),
    Case("segment-nan", base(), FIT + ["--segment", "nan"], ("--segment",)),
    Case("segment-inf", base(), FIT + ["--segment", "inf"], ("--segment",)),
    Case("fit-twice-leading-zero", base(), ["--fit", "plant.joint_stiffness[1]", "--fit", "plant.joint_stiffness[01]"],
         ("plant.joint_stiffness[01]",)),
    Case("noise-twice", base(), FIT + ["--noise", "x=1e-5", "--noise", "x=2e-5"], ("--noise x", "twice")),
    Case("json-onto-the-record", base(), FIT + ["--json", "rec.csv"], ("--json 'rec.csv'", "a record")),
    Case("plot-onto-the-json", base(), FIT + ["--plot", "same.json", "--json", "same.json"], ("same.json", "both")),
]

IDENTIFY = DATA + FITS + COLUMNS + NOISE + FLAGS


def _id(c):
    return c.id


# ---------------------------------------------------------------- running a case

def _snapshot(d):
    return {str(p.relative_to(d)): (p.stat().st_mtime_ns, p.stat().st_size if p.is_file() else -1)
            for p in d.rglob("*")}


def _unblock(d):
    """Open every FIFO in ``d`` for writing and close it: a reader blocked in open() sees EOF."""
    for p in d.iterdir():
        if p.is_fifo():
            try:
                os.close(os.open(p, os.O_WRONLY | os.O_NONBLOCK))
            except OSError:
                pass


def run_cli(argv, d) -> int:
    """``main(argv)`` in a worker thread: its exit code (argparse's SystemExit included); an
    exception it raises is raised here; past `TIMEOUT` the case fails (a FIFO is unblocked)."""
    box = {}

    def target():
        try:
            box["code"] = main(argv)
        except SystemExit as e:
            box["code"] = e.code
        except BaseException as e:  # noqa: BLE001 - handed to the test's thread
            box["error"] = e

    worker = threading.Thread(target=target, daemon=True)
    worker.start()
    worker.join(TIMEOUT)
    if worker.is_alive():
        _unblock(d)
        worker.join(5.0)
        pytest.fail(f"jflex {' '.join(argv)} did not finish within {TIMEOUT:g} s (blocked?)")
    if "error" in box:
        raise box["error"]
    return box["code"]


def refused(argv, d, capsys, names, written) -> str:
    before = _snapshot(d)
    code = run_cli(argv, d)
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert code == 2, (code, captured.err)
    assert len(lines) == 1 and lines[0].startswith("jflex: error:"), captured.err
    assert "Traceback" not in captured.err
    for name in names:
        assert name in lines[0], (name, lines[0])
    for name in written:
        assert not (d / name).exists(), f"{name} was written"
    assert _snapshot(d) == before, "a file was created or modified"
    return lines[0]


def test_the_tables_are_whole():
    ids = [c.id for c in IDENTIFY] + [i for _, i, _ in EXCITE]
    assert len(ids) == len(set(ids)) and len(ids) >= 80


@pytest.mark.parametrize("case", IDENTIFY, ids=_id)
def test_identify_refuses_bad_input_before_any_fit(case, tmp_path, monkeypatch, capsys):
    def no_fit(*args, **kw):
        raise FitStarted(f"{case.id}: a fit started")

    monkeypatch.setattr(_identification, "identify", no_fit)
    monkeypatch.setattr(_identification, "frequency_start", no_fit)
    monkeypatch.chdir(tmp_path)
    argv = ["identify", *case.records(tmp_path), *OUTS, *case.argv]   # (a case's --json wins)
    refused(argv, tmp_path, capsys, case.names, WRITTEN)


# ---------------------------------------------------------------- the excite cases

def E(*extra, out: bool = True):
    return ["excite", *(["--out", "rec.csv"] if out else []), "--json", "out.json", *extra]


EXCITE = [
    (E("--band", "0.1:600"), "band-beyond-nyquist", ("--band 0.1:600", "500 Hz")),
    (E("--band", "5"), "band-one-number", ("--band 5",)),
    (E("--band", "5:1"), "band-reversed", ("--band 5:1",)),
    (E("--band", "nan:5"), "band-nan", ("--band nan:5",)),
    (E("--amplitude", "0"), "amplitude-zero", ("--amplitude 0",)),
    (E("--amplitude", "nan"), "amplitude-nan", ("--amplitude nan",)),
    (E("--amplitude", "inf"), "amplitude-inf", ("--amplitude inf",)),
    (E("--duration", "-1"), "duration-negative", ("--duration -1",)),
    (E("--duration", "1e-4"), "duration-one-sample", ("--duration", "at least 2")),
    (E("--sample-rate", "0"), "sample-rate-zero", ("--sample-rate 0",)),
    (E("--sample-rate", "inf"), "sample-rate-inf", ("--sample-rate inf",)),
    (E("--pd", "20"), "pd-one-gain", ("--pd '20'", "malformed")),
    (E("--pd=-1,2"), "pd-negative-kp", ("--pd '-1,2'", "KP")),
    (E("--pd", "-1,2"), "pd-negative-kp-argparse", ("--pd",)),     # argparse takes -1,2 for a flag
    (E("--pd", "20,inf"), "pd-inf", ("--pd '20,inf'",)),
    (E("--outputs", "theta1"), "outputs-no-x", ("--outputs 'theta1'",)),
    (E("--outputs", "x,theta3"), "outputs-theta3", ("--outputs 'x,theta3'",)),
    (E("--outputs", "x,x"), "outputs-twice", ("--outputs 'x,x'",)),
    (E("--signal", "square"), "signal-square", ("--signal", "square")),
    (E("--loop", "closed"), "loop-closed", ("--loop", "closed")),
    (E("--seed", "-1"), "seed-negative", ("--seed",)),
    (E("--signal", "multisine", "--band", "0:0.1", "--duration", "3"), "multisine-no-line", ("--band 0:0.1",)),
    (E("--out", "sub"), "out-a-folder", ("--out 'sub'", "folder")),
    (E(out=False), "out-missing", ("--out",)),
    (E("--set", "plant.joint_stiffness=[5.0]"), "excite-set-bad-plant", ("joint_stiffness",)),
    (E("--band", "0:1e-299"), "band-a-bit-longer-than-the-record", ("--band 0:1e-299", "PRBS bit", "constant")),
]


@pytest.mark.parametrize("argv, names", [(a, n) for a, _, n in EXCITE], ids=[i for _, i, _ in EXCITE])
def test_excite_refuses_bad_arguments(argv, names, tmp_path, monkeypatch, capsys):
    (tmp_path / "sub").mkdir()
    monkeypatch.chdir(tmp_path)
    refused(list(argv), tmp_path, capsys, names, ("rec.csv", "out.json"))


def test_excite_estimates_its_size_and_refuses_what_needs_force(tmp_path, monkeypatch, capsys):
    """1e8 samples of the 6-state plant: about 36 GiB (1e6 samples measured at 0.4 GB above the
    interpreter), refused on a machine of 16 GiB without --force."""
    import jflex.io._budget

    monkeypatch.setattr(jflex.io._budget, "machine_memory", lambda: 16.0 * 2**30)
    monkeypatch.chdir(tmp_path)
    line = refused(E("--duration", "99999"), tmp_path, capsys, ("--duration 99999", "GiB", "--force"),
                   ("rec.csv", "out.json"))
    assert "35.8 GiB" in line, line


# ---------------------------------------------------------------- end to end

def test_excite_then_identify_recovers_the_stiffnesses(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    true_k = [5.5, 450.0]
    assert main(["excite", "--set", "plant.joint_stiffness=[5.5, 450.0]", "--set", "simulation.noise_std=1e-5",
                 "--set", "sensors.theta_noise=1e-5", "--outputs", "x,theta1,theta2", "--duration", "3",
                 "--out", "rec.csv"]) == 0
    rec = jflex.read_record("rec.csv")
    assert rec.time.size == 3000 and list(rec.outputs) == ["x", "theta1", "theta2"]
    assert rec.sample_period == pytest.approx(1e-3)

    keys = ["plant.joint_stiffness[0]", "plant.joint_stiffness[1]"]
    assert main(["identify", "rec.csv", "--fit", keys[0], "--fit", keys[1], "--json", "id.json",
                 "--write-config", "id.toml"]) == 0
    capsys.readouterr()
    res = json.loads((tmp_path / "id.json").read_text())
    for key in ("parameters", "covariance", "correlation", "keys", "fit_percent", "noise_std", "modes",
                "iterations", "converged", "cost", "records", "wall_s"):
        assert key in res, key
    assert res["keys"] == keys and res["converged"] is True
    assert np.shape(res["covariance"]) == (2, 2) and np.shape(res["correlation"]) == (2, 2)
    np.testing.assert_allclose(np.diag(res["correlation"]), 1.0, rtol=1e-9)
    for key in ("omega_n", "omega_n_std", "zeta", "zeta_std"):
        assert len(res["modes"][key]) == 2, key
    assert set(res["noise_std"]) == {"x", "theta1", "theta2"}
    assert set(res["fit_percent"]["rec.csv"]) == {"x", "theta1", "theta2"}
    assert res["records"] == [{"file": "rec.csv", "samples": 3000, "sample_period": pytest.approx(1e-3)}]
    values = []
    for key, k in zip(keys, true_k):
        p = res["parameters"][key]
        assert set(p) >= {"value", "std", "ci95", "start"}, p
        assert p["std"] > 0 and p["ci95"][0] < p["value"] < p["ci95"][1]
        assert abs(p["value"] - k) < 3 * p["std"], (key, p)
        assert abs(p["value"] - k) < 0.01 * k, (key, p)
        values.append(p["value"])
    assert jflex.resolve_config("id.toml")["plant"]["joint_stiffness"] == values
