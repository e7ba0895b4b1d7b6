"""Measured records (`jflex.identification._records`) and identification inputs (`jflex.identification._excitation`): every
refusal is one line naming the file and the line or column (or the CLI flag); records round-trip
bit for bit; the excitation signals are deterministic, bounded and put their power in the band."""

import os
import re
import threading

import numpy as np
import pytest

from jflex.identification._excitation import (LFSR_TAPS, MAX_LINES, SIGNALS, excitation, lfsr_bits, multisine_lines,
                               parse_band, prbs_hold)
from jflex.identification._records import output_names, Record, check_records, parse_columns, read_record, write_record

GOOD = "time,u,x\n0,0,0\n0.001,1,0.1\n0.002,2,0.2\n"

# (id, file text, read_record keyword arguments, pieces the message must hold)
BAD_RECORDS = [
    ("empty", "", {}, ["is empty"]),
    ("blank", "\n  \n\t\n", {}, ["is empty"]),
    ("comments only", "# a\n  # b\n\n", {}, ["has no header line"]),
    ("header only", "# c\ntime,u,x\n", {}, ["line 2: a header with no data rows"]),
    ("one row", "time,u,x\n0,0,0\n", {}, ["has 1 data row, at least 2 are needed"]),
    ("no x", "time,u,y\n0,0,0\n0.1,0,0\n", {},
     ["has no column 'x' (required: time, u, x; found: time, u, y; --columns x=HEADER maps another name)"]),
    ("no time", "t,u,x\n0,0,0\n0.1,0,0\n", {}, ["has no column 'time'", "found: t, u, x"]),
    ("no u", "time,force,x\n0,0,0\n0.1,0,0\n", {}, ["has no column 'u'"]),
    ("repeated header", "# c\ntime,u,x,u\n0,0,0,0\n", {}, ["line 2: column 'u' appears twice"]),
    ("unnamed column", "time,,x\n0,0,0\n", {}, ["line 1: column 2 of the header has no name"]),
    ("mapped header absent", GOOD, {"columns": {"x": "cart_pos"}},
     ["has no column 'cart_pos' (mapped by --columns x=cart_pos; found: time, u, x)"]),
    ("not a number", "# c\n\ntime,u,x\n0,0,0\n0.001,1,0\n0.002,abc,0\n0.003,1,0\n", {},
     ["line 6: 'abc' in column 'u' is not a number"]),
    ("empty field", "time,u,x\n0,0,0\n0.001,,0\n", {}, ["line 3: '' in column 'u' is not a number"]),
    ("mapped not a number", "t,u,cart_pos\n0,0,0\n0.1,0,?\n", {"columns": {"x": "cart_pos", "time": "t"}},
     ["line 3: '?' in column 'cart_pos' is not a number"]),
    ("too few fields", "time,u,x\n0,0,0\n0.001,1\n", {}, ["line 3: 2 fields, the header has 3"]),
    ("too many fields", "time,u,x\n0,0,0\n0.001,1,0,7\n", {}, ["line 3: 4 fields, the header has 3"]),
    ("nan", "time,u,x\n0,0,0\n# c\n0.001,1,nan\n", {},
     ["line 4: nan in column 'x' (every value must be finite)"]),
    ("inf", "time,u,x\n0,inf,0\n0.001,1,0\n", {}, ["line 2: inf in column 'u' (every value must be finite)"]),
    ("-inf", "time,u,x\n0,0,0\n-Infinity,1,0\n", {}, ["line 3: -inf in column 'time'"]),
    ("python's underscores", "time,u,x\n0,0,0\n0.001,1_000,0\n", {}, ["line 3: '1_000' in column 'u' is not a number"]),
    ("hex", "time,u,x\n0,0,0\n0.001,0x1p3,0\n", {}, ["line 3: '0x1p3' in column 'u' is not a number"]),
    ("huge", "time,u,x\n0,0,0\n0.001,1,1e308\n", {}, ["line 3: 1e308 in column 'x' is beyond ±1e+100"]),
    ("not increasing", "time,u,x\n" + "".join(f"{k / 1000!r},0,0\n" for k in range(12)) + "0.011,0,0\n", {},
     ["line 14: time 0.011 does not increase (previous 0.011)"]),
    ("decreasing", "time,u,x\n0,0,0\n0.001,0,0\n0.0005,0,0\n", {},
     ["line 4: time 0.0005 does not increase (previous 0.001)"]),
    ("not uniform", "time,u,x\n" + "".join(f"{k / 1000!r},0,0\n" for k in range(38)) + "0.039,0,0\n", {},
     ["line 40: time step 0.002 s differs from the record's 0.001 s by more than 1 % "
      "(time must be uniformly sampled)"]),
    ("theta beyond the links", "time,u,x,theta1,theta3\n0,0,0,0,0\n", {},
     ["has column 'theta3' but the plant has 2 links (theta1, theta2)"]),
    ("theta beyond one link", "time,u,x,theta2\n0,0,0,0\n", {"n_links": 1},
     ["has column 'theta2' but the plant has 1 link (theta1)"]),
    ("mapped theta beyond the links", "time,u,x,a\n0,0,0,0\n", {"columns": {"theta3": "a"}},
     ["--columns theta3=a is invalid: the plant has 2 links"]),
    ("bad column name", GOOD, {"columns": {"y": "x"}},
     ["--columns y=x is invalid: 'y' is not a record column"]),
]


@pytest.mark.parametrize("text, kwargs, pieces", [c[1:] for c in BAD_RECORDS],
                         ids=[c[0] for c in BAD_RECORDS])
def test_bad_record_refused(tmp_path, text, kwargs, pieces):
    path = tmp_path / "a.csv"
    path.write_text(text)
    with pytest.raises(ValueError) as e:
        read_record(path, **kwargs)
    msg = str(e.value)
    assert "\n" not in msg
    if not msg.startswith("--columns"):
        assert f"record '{path}'" in msg
    for piece in pieces:
        assert piece in msg, msg


def _make_folder(p):
    p.mkdir()


def _make_latin1(p):
    p.write_bytes("time,u,x\n# caf\xe9\n".encode("latin-1"))


@pytest.mark.parametrize("make, reason", [
    (None, "cannot be read: No such file or directory"),
    (_make_folder, "cannot be read: it is a folder, not a file"),
    (_make_latin1, "cannot be read: not UTF-8 text (byte 14)"),
    (os.mkfifo, "cannot be read: it is a FIFO (named pipe), not a regular file"),
], ids=["missing", "folder", "latin-1", "fifo"])
def test_unreadable_record_refused(tmp_path, make, reason):
    path = tmp_path / "a.csv"
    if make:
        make(path)
    with pytest.raises(ValueError, match="^" + re.escape(f"record '{path}': {reason}")):
        read_record(path)


def test_fifo_never_blocks(tmp_path):
    """A FIFO with no writer would block an ordinary open: it is refused at once instead."""
    path = tmp_path / "pipe.csv"
    os.mkfifo(path)
    result = []

    def read():
        try:
            read_record(path)
        except ValueError as e:
            result.append(str(e))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(timeout=5)
    assert not reader.is_alive(), "read_record blocked on a FIFO"
    assert result and "FIFO" in result[0]


@pytest.mark.skipif(not os.path.exists("/dev/null"), reason="no /dev/null")
def test_device_refused():
    with pytest.raises(ValueError, match="record '/dev/null': cannot be read: it is a device"):
        read_record("/dev/null")


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root reads any file")
def test_unreadable_permission_refused(tmp_path):
    path = tmp_path / "a.csv"
    path.write_text(GOOD)
    path.chmod(0)
    with pytest.raises(ValueError, match="cannot be read: Permission denied"):
        read_record(path)


def test_round_trip_bit_for_bit(tmp_path):
    rng = np.random.default_rng(1)
    k = 500
    time = 12.345 + np.arange(k) / 1000.0
    # every magnitude a record accepts: subnormal to 1e100 (jflex.identification._records.LARGEST)
    u = rng.normal(size=k) * 10.0 ** rng.integers(-300, 100, k)
    u[:3] = [-0.0, 5e-324, 1e100]
    outputs = {"theta2": rng.normal(size=k), "x": rng.normal(size=k) * 1e-9, "theta1": rng.normal(size=k)}
    path = tmp_path / "sub" / "r.csv"
    write_record(path, time, u, outputs, comments=["measured on rig 2", "two\nlines"])
    text = path.read_text()
    assert text.splitlines()[:4] == ["# measured on rig 2", "# two", "# lines", "time,u,x,theta1,theta2"]
    r = read_record(path)
    assert r.file == str(path)
    assert list(r.outputs) == ["x", "theta1", "theta2"]
    for got, want in [(r.time, time), (r.u, u)] + [(r.outputs[n], outputs[n]) for n in outputs]:
        assert got.dtype == np.float64
        assert np.array_equal(got.view(np.int64), want.view(np.int64))   # bit for bit, -0.0 included
    assert r.sample_period == pytest.approx(1e-3, rel=1e-9)
    assert not [p for p in path.parent.iterdir() if p.name != "r.csv"]    # no temporary left


@pytest.mark.parametrize("outputs, u, match", [
    ({"theta1": np.zeros(3)}, np.zeros(3), "outputs need 'x'"),
    ({"x": np.zeros(3), "y": np.zeros(3)}, np.zeros(3), "output 'y' is not x or thetaI"),
    ({"x": np.zeros(2)}, np.zeros(3), "'x' has shape"),
    ({"x": np.zeros(3)}, np.array([0, np.nan, 0]), "'u' holds values that are not finite"),
])
def test_write_record_refuses(tmp_path, outputs, u, match):
    with pytest.raises(ValueError, match=match):
        write_record(tmp_path / "w.csv", np.arange(3.0), u, outputs)
    assert not list(tmp_path.iterdir())


def test_comments_blank_lines_and_other_columns(tmp_path):
    path = tmp_path / "c.csv"
    text = ("\ufeff# rig 2\n\n   # indented comment\ntime, u ,x,theta1,notes\n\n0,1,2,3,hello\n# mid\n"
            "0.5,4,5,6,\"a, quoted\"\n  \n1.0,7,8,9,x\n# end\n")
    path.write_bytes(text.replace("\n", "\r\n").encode())
    r = read_record(path)
    np.testing.assert_array_equal(r.time, [0, 0.5, 1.0])
    np.testing.assert_array_equal(r.u, [1, 4, 7])
    assert list(r.outputs) == ["x", "theta1"]
    np.testing.assert_array_equal(r.outputs["theta1"], [3, 6, 9])
    assert r.sample_period == 0.5
    path.write_text(text.replace("1.0,7,8,9,x", "1.0,7,z,9,x"))
    with pytest.raises(ValueError, match=r"line 10: 'z' in column 'x' is not a number"):
        read_record(path)


def test_columns_mapping(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text("t,force,cart_pos,ang2,ang1,x\n0,1,2,3,4,99\n0.1,5,6,7,8,99\n")
    cols = parse_columns(["time=t", "u=force", "x=cart_pos", " theta1 = ang1 ", "theta2=ang2"])
    assert cols == {"time": "t", "u": "force", "x": "cart_pos", "theta1": "ang1", "theta2": "ang2"}
    r = read_record(path, columns=cols)
    assert list(r.outputs) == ["x", "theta1", "theta2"]
    np.testing.assert_array_equal(r.outputs["x"], [2, 6])           # the column 'x' is ignored
    np.testing.assert_array_equal(r.outputs["theta1"], [4, 8])
    np.testing.assert_array_equal(r.u, [1, 5])
    path.write_text("time,u,x,theta1,theta2\n0,0,0,1,2\n0.1,0,0,1,2\n")   # swapping two columns
    r = read_record(path, columns={"theta1": "theta2", "theta2": "theta1"})
    np.testing.assert_array_equal(r.outputs["theta1"], [2, 2])
    path.write_text("time,u,x,theta3\n0,0,0,1\n0.1,0,0,1\n")            # theta3 read as theta1
    assert list(read_record(path, columns={"theta1": "theta3"}).outputs) == ["x", "theta1"]
    assert output_names(3) == ["x", "theta1", "theta2", "theta3"]


@pytest.mark.parametrize("items, match", [
    (["x"], "--columns 'x' is malformed: expected NAME=HEADER"),
    (["=a"], "--columns '=a' is malformed"),
    (["x="], "--columns 'x=' is malformed"),
    (["y=a"], "--columns y=a is invalid: 'y' is not a record column"),
    (["theta0=a"], "'theta0' is not a record column"),
    (["theta01=a"], "'theta01' is not a record column"),
    (["x=a", "x=b"], r"--columns maps 'x' twice \(x=a and x=b\)"),
    (["x=a", "u=a"], r"--columns maps header 'a' twice \(x and u\)"),
])
def test_parse_columns_refuses(items, match):
    with pytest.raises(ValueError, match=match):
        parse_columns(items)


def _record(name, seconds, outputs=("x",), dt=0.01, force=1.0):
    t = np.arange(round(seconds / dt) + 1) * dt
    return Record(name, t, force * np.sin(t), {o: np.zeros_like(t) for o in outputs}, dt)


def test_check_records():
    a, b = _record("a.csv", 2.0), _record("b.csv", 3.0, ("x", "theta1"))
    check_records([a, b], n_parameters=201 + 2 * 301, slowest_period=1.07)
    with pytest.raises(ValueError, match=r"^record 'c.csv' lasts 0.5 s, shorter than one period of the "
                                         r"plant's slowest mode \(1.07 s\): record for longer$"):
        check_records([a, _record("c.csv", 0.5)], 3, slowest_period=1.07)
    with pytest.raises(ValueError, match=r"the records \(a.csv, b.csv\) hold 803 output samples in all "
                                         r"\(rows × outputs\), fewer than the 804 parameters"):
        check_records([a, b], 804)
    with pytest.raises(ValueError, match="record 'd.csv' has no output 'x'"):
        check_records([a, _record("d.csv", 2.0, ("theta1",))], 3)
    with pytest.raises(ValueError, match="no records given"):
        check_records([], 3)
    with pytest.raises(ValueError, match="slowest_period"):
        check_records([a], 3, slowest_period=float("nan"))
    with pytest.raises(ValueError, match="record 'e.csv' holds no excitation: its force and every output are constant"):
        check_records([a, _record("e.csv", 2.0, force=0.0)], 3)


# excitation ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("signal", SIGNALS)
def test_excitation_length_bound_determinism(signal):
    t, u = excitation(signal, 4.0, 500.0, 2.5, (0.5, 20.0), seed=7)
    assert t.shape == u.shape == (2000,)
    np.testing.assert_array_equal(t, np.arange(2000) / 500.0)
    assert np.all(np.abs(u) <= 2.5) and np.max(np.abs(u)) > 2.4
    t2, u2 = excitation(signal, 4.0, 500.0, 2.5, (0.5, 20.0), seed=7)
    assert np.array_equal(u, u2)
    other = excitation(signal, 4.0, 500.0, 2.5, (0.5, 20.0), seed=8)[1]
    assert np.array_equal(u, other) == (signal != "prbs")     # only the PRBS uses the seed
    assert excitation(signal, 1.2345, 100.0, 1.0, (1.0, 20.0))[0].size == round(1.2345 * 100)


@pytest.mark.parametrize("sample_rate, high, hold", [(1000, 20, 20), (1000, 40, 10), (1000, 30, 13),
                                                     (1000, 500, 1), (100, 1, 40), (1e4, 1e3, 4)])
def test_prbs_hold_rule(sample_rate, high, hold):
    assert prbs_hold(sample_rate, high) == hold
    t, u = excitation("prbs", 3.0, sample_rate, 1.5, (0.0, high), seed=3)
    assert set(np.unique(u)) == {-1.5, 1.5}
    switches = np.flatnonzero(np.diff(u)) + 1
    assert np.all(switches % hold == 0)                      # held for whole multiples of hold
    assert np.any(np.diff(np.concatenate([[0], switches])) == hold)


def _gf2_mulmod(a, b, poly, n):
    r = 0
    while b:
        if b & 1:
            r ^= a
        b >>= 1
        a <<= 1
        if a >> n & 1:
            a ^= poly
    return r


def _gf2_x_power(e, poly, n):
    r, b = 1, 2
    while e:
        if e & 1:
            r = _gf2_mulmod(r, b, poly, n)
        b = _gf2_mulmod(b, b, poly, n)
        e >>= 1
    return r


def _prime_factors(m):
    out, d = set(), 2
    while d * d <= m:
        while m % d == 0:
            out.add(d)
            m //= d
        d += 1
    return out | ({m} if m > 1 else set())


def test_lfsr_taps_are_primitive():
    """x has order 2^n − 1 modulo each polynomial: every register length gives a maximal sequence."""
    for n, taps in LFSR_TAPS.items():
        poly, order = sum(1 << t for t in taps) | 1, 2**n - 1
        assert _gf2_x_power(order, poly, n) == 1, n
        assert all(_gf2_x_power(order // q, poly, n) != 1 for q in _prime_factors(order)), n


@pytest.mark.parametrize("n", [10, 12])
def test_lfsr_bits_match_the_register(n):
    state = np.random.default_rng(n).integers(0, 2, n).astype(np.uint8)
    fast = lfsr_bits(n, state, 3 * (2**n - 1))
    slow = list(state)
    for m in range(n, fast.size):
        bit = slow[m - n]
        for j in LFSR_TAPS[n][1:]:
            bit ^= slow[m - n + j]
        slow.append(bit)
    np.testing.assert_array_equal(fast, slow)
    period = 2**n - 1
    assert np.array_equal(fast[:period], fast[period:2 * period])
    assert fast[:period].sum() == 2 ** (n - 1)               # a maximal sequence: one 1 more than 0s


def test_chirp_sweeps_the_band():
    low, high, fs = 0.5, 20.0, 1000.0
    t, u = excitation("chirp", 10.0, fs, 1.0, (low, high))
    assert u[0] == 0 and u[-1] == 0
    taper = 500                                                         # 5 % of the samples
    w = 0.5 * (1 - np.cos(np.pi * np.arange(taper) / taper))
    assert np.all(np.abs(u[:taper]) <= w + 1e-12) and np.all(np.abs(u[-taper:]) <= w[::-1] + 1e-12)
    tt, v = t[1:-1], u[1:-1]
    j = np.flatnonzero(v[:-1] * v[1:] < 0)
    crossing = tt[j] - v[j] * (tt[j + 1] - tt[j]) / (v[j + 1] - v[j])  # zero crossings
    freq = 0.5 / np.diff(crossing)
    mid = 0.5 * (crossing[1:] + crossing[:-1])
    slope, start = np.polyfit(mid, freq, 1)
    assert start == pytest.approx(low, abs=0.05)
    assert start + slope * t[-1] == pytest.approx(high, rel=0.01)
    assert freq.min() > 0.9 * low and freq.max() < 1.02 * high


@pytest.mark.parametrize("duration, sample_rate, band", [
    (10.0, 1000.0, (2.0, 30.0)), (10.0003, 500.0, (0.0, 5.0)),
    (7.0, 200.0, (0.3, 100.0)), (100.0, 400.0, (0.1, 100.0))])
def test_multisine_power_in_band(duration, sample_rate, band):
    t, u = excitation("multisine", duration, sample_rate, 3.0, band)
    assert np.max(np.abs(u)) == pytest.approx(3.0, rel=1e-12)
    power = np.abs(np.fft.rfft(u)) ** 2
    f = np.fft.rfftfreq(u.size, 1 / sample_rate)
    inside = (f >= band[0]) & (f <= band[1])
    assert power[inside].sum() > 0.99 * power.sum()
    lines = np.flatnonzero(power > 1e-12 * power.max())
    np.testing.assert_array_equal(lines, multisine_lines(u.size, sample_rate, *band))
    assert 0 < lines.size <= MAX_LINES and 0 not in lines


BAD_EXCITATIONS = [
    (("sine", 1.0, 100.0, 1.0, (0.1, 20.0)), "--signal 'sine' is invalid: one of prbs, chirp, multisine"),
    (("prbs", 0.0, 100.0, 1.0, (0.1, 20.0)), "--duration 0 is invalid: expected a positive"),
    (("prbs", float("inf"), 100.0, 1.0, (0.1, 20.0)), "--duration inf is invalid"),
    (("prbs", 0.01, 100.0, 1.0, (0.1, 20.0)),
     "--duration 0.01 is invalid: at --sample-rate 100 it gives 1 sample"),
    (("prbs", 1e9, 1000.0, 1.0, (0.1, 20.0)), "--duration 1e+09 is invalid: at --sample-rate 1000 it gives"),
    (("chirp", 1.0, -5.0, 1.0, (0.1, 2.0)), "--sample-rate -5 is invalid"),
    (("chirp", 1.0, 100.0, float("nan"), (0.1, 20.0)), "--amplitude nan is invalid"),
    (("chirp", 1.0, 100.0, True, (0.1, 20.0)), "--amplitude True is invalid"),
    (("chirp", 1.0, 1000.0, 1.0, (0.1, 600.0)),
     "--band 0.1:600 is invalid: the band must lie within 0 … 500 Hz (half the sample rate)"),
    (("chirp", 1.0, 100.0, 1.0, (20.0, 10.0)),
     "--band 20:10 is invalid: expected LOW:HIGH in Hz with 0 ≤ LOW < HIGH"),
    (("chirp", 1.0, 100.0, 1.0, (-1.0, 10.0)), "--band -1:10 is invalid"),
    (("chirp", 1.0, 100.0, 1.0, (1.0,)), "--band (1.0,) is invalid"),
    (("multisine", 1.0, 100.0, 1.0, (0.2, 0.5)), "--band 0.2:0.5 is invalid: it holds no multisine line"),
]


@pytest.mark.parametrize("args, message", BAD_EXCITATIONS, ids=[m.split(" ")[0] for _, m in BAD_EXCITATIONS])
def test_bad_excitation_refused(args, message):
    with pytest.raises(ValueError) as e:
        excitation(*args)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_bad_seed_refused():
    with pytest.raises(ValueError, match="--seed -1 is invalid"):
        excitation("prbs", 1.0, 100.0, 1.0, (0.1, 20.0), seed=-1)


def test_parse_band():
    assert parse_band("0.1:20") == (0.1, 20.0)
    assert parse_band(" 0 : 5 ") == (0.0, 5.0)
    for text in ["0.1-20", "a:b", "1:2:3", "", ":", "nan:20", "1:inf"]:
        with pytest.raises(ValueError,
                           match=f"--band {text} is invalid: expected LOW:HIGH in Hz, like 0.1:20"):
            parse_band(text)
    for text in ["20:10", "-1:5", "3:3"]:
        with pytest.raises(ValueError, match=f"--band {text} is invalid: expected 0 ≤ LOW < HIGH"):
            parse_band(text)
