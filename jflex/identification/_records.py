"""Measured records: CSV files of a cart's input force and its measured outputs, read and checked.

A record is a CSV file with one header line. Lines whose first non-blank character is ``#``
are comments (anywhere in the file) and blank lines are ignored. The columns ``time`` (s,
uniformly sampled, strictly increasing), ``u`` (N, the force on the cart) and ``x`` (m, the
cart's position) are required; ``theta1`` … ``thetaN`` (rad, one per link) are optional; any
other column is ignored. A ``columns`` mapping NAME→HEADER (``--columns x=cart_pos``) reads a
column under another header name.

Every refusal is a one-line ``ValueError`` that names the file and the line (1-based, as an
editor counts it) or the column.
"""

from __future__ import annotations

import csv
import math
import re
from typing import NamedTuple

import numpy as np

from ..io._atomic import write_text_atomic
from ..io._input_files import read_text

REQUIRED = ("time", "u", "x")
_THETA = re.compile(r"theta([1-9][0-9]*)")
_NUMBER = "%.17g"   # float64 round-trips exactly
# a CSV number: decimal digits with an optional sign, point and exponent (not Python's 1_000,
# nan, inf or 0x1p3)
_CSV_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
LARGEST = 1e100     # beyond this no measurement in SI units; squares of 1e155 overflow


class Record(NamedTuple):
    """A record read by `read_record`."""

    file: str              # the path as given
    time: np.ndarray       # (T,) s
    u: np.ndarray          # (T,) N
    outputs: dict          # name -> (T,) array, in the order x, theta1, theta2, … (those present)
    sample_period: float   # s, the median time step


def output_names(n_links: int) -> list[str]:
    """The output names of an ``n_links``-link plant: ``["x", "theta1", …, "thetaN"]``."""
    return ["x"] + [f"theta{i}" for i in range(1, n_links + 1)]


def _is_name(name) -> bool:
    """``name`` is a record column: time, u, x or thetaI (I ≥ 1)."""
    return isinstance(name, str) and (name in REQUIRED or _THETA.fullmatch(name) is not None)


def parse_columns(items) -> dict:
    """``--columns NAME=HEADER`` items as a dict NAME→HEADER. NAME is time, u, x or thetaI;
    a malformed item, an unknown NAME, a NAME given twice or a HEADER used twice is refused."""
    out: dict = {}
    for item in items:
        name, eq, header = str(item).partition("=")
        name, header = name.strip(), header.strip()
        if not eq or not name or not header:
            raise ValueError(f"--columns '{item}' is malformed: expected NAME=HEADER, like x=cart_pos")
        if name in out:
            raise ValueError(f"--columns maps '{name}' twice ({name}={out[name]} and {name}={header})")
        out[name] = header
    return _checked_columns(out)


def _checked_columns(columns) -> dict:
    """A ``columns`` mapping, checked: names valid, headers non-empty strings, none used twice."""
    if not isinstance(columns, dict):
        raise ValueError(f"--columns {columns!r} is invalid: expected a mapping NAME=HEADER")
    seen: dict = {}
    for name, header in columns.items():
        if not _is_name(name):
            raise ValueError(f"--columns {name}={header} is invalid: '{name}' is not a record column "
                             "(time, u, x or theta1 … thetaN are accepted)")
        if not isinstance(header, str) or not header.strip():
            raise ValueError(f"--columns {name}={header!r} is invalid: the header must be a non-empty name")
        if header in seen:
            raise ValueError(f"--columns maps header '{header}' twice ({seen[header]} and {name})")
        seen[header] = name
    return dict(columns)


def _lines(path) -> tuple[list[tuple[int, list[str]]], bool]:
    """``(line number, fields)`` of each line that is neither blank nor a comment, and whether
    the file is blank (nothing but white space)."""
    text, out = read_text(path, f"record '{path}'", encoding="utf-8-sig"), []
    for n, line in enumerate(re.split(r"\r\n|\r|\n", text), start=1):   # Unix, Windows and old Mac ends
        if line.strip() and not line.lstrip().startswith("#"):
            try:
                out.append((n, [f.strip() for f in next(csv.reader([line]))]))
            except csv.Error as e:
                raise ValueError(f"record '{path}', line {n}: not a CSV line ({e})") from None
    return out, not text.strip()


def _header(where: str, line: int, fields: list[str]) -> None:
    """Refuse an empty or repeated header name."""
    for i, name in enumerate(fields):
        if not name:
            raise ValueError(f"{where}, line {line}: column {i + 1} of the header has no name")
        if name in fields[:i]:
            raise ValueError(f"{where}, line {line}: column '{name}' appears twice in the header")


def _links(n: int) -> str:
    """``2 links (theta1, theta2)``: the plant's links and the angle columns it accepts."""
    names = ", ".join(output_names(n)[1:]) if n <= 3 else f"theta1 … theta{n}"
    return f"{n} link{'s' * (n != 1)} ({names})"


def _select(where: str, header: list[str], columns: dict, n_links: int) -> dict:
    """NAME → index into the header, in the order time, u, x, theta1, … (those present)."""
    found = ", ".join(header)
    for name, h in columns.items():
        m = _THETA.fullmatch(name)
        if m and int(m.group(1)) > n_links:
            raise ValueError(f"--columns {name}={h} is invalid: the plant has {_links(n_links)}")
        if h not in header:
            raise ValueError(f"{where} has no column '{h}' (mapped by --columns {name}={h}; found: {found})")
    mapped = set(columns.values())
    for h in header:
        m = _THETA.fullmatch(h)
        if m and int(m.group(1)) > n_links and h not in mapped:
            raise ValueError(f"{where} has column '{h}' but the plant has {_links(n_links)}: "
                             "drop the column, or --columns maps it to another name")
    chosen = {}
    for name in ["time", "u"] + output_names(n_links):
        h = columns.get(name, name if name not in mapped else None)
        if h in header:
            chosen[name] = header.index(h)
        elif name in REQUIRED:
            raise ValueError(f"{where} has no column '{name}' (required: {', '.join(REQUIRED)}; found: "
                             f"{found}; --columns {name}=HEADER maps another name)")
    return chosen


def _number(where: str, line: int, field: str, header: str) -> float:
    """One field as a CSV number, finite and within ±`LARGEST`."""
    try:
        v = float(field)
    except ValueError:
        v = None
    if v is not None and not math.isfinite(v):
        raise ValueError(f"{where}, line {line}: {v} in column '{header}' (every value must be finite)")
    if v is None or not _CSV_NUMBER.fullmatch(field.strip()):
        raise ValueError(f"{where}, line {line}: '{field}' in column '{header}' is not a number (a CSV number: "
                         f"digits with an optional sign, point and exponent)")
    if abs(v) > LARGEST:
        raise ValueError(f"{where}, line {line}: {field.strip()} in column '{header}' is beyond ±{LARGEST:g} "
                         f"(not a value in SI units: s, N, m, rad)")
    return v


def _values(where: str, rows, header: list[str], chosen: dict) -> dict:
    """NAME → float array of the chosen columns; each field a finite number, each row whole."""
    for line, fields in rows:
        if len(fields) != len(header):
            raise ValueError(f"{where}, line {line}: {len(fields)} fields, the header has {len(header)}")
    out = {}
    for name, i in chosen.items():
        col = np.empty(len(rows))
        for k, (line, fields) in enumerate(rows):
            col[k] = _number(where, line, fields[i], header[i])
        out[name] = col
    return out


def _sample_period(where: str, time: np.ndarray, lines: np.ndarray) -> float:
    """The median step of ``time``, which must increase strictly and uniformly (within 1 %)."""
    if time.size < 2:
        raise ValueError(f"{where} has {time.size} data row, at least 2 are needed")
    step = np.diff(time)
    bad = np.flatnonzero(step <= 0)
    if bad.size:
        k = bad[0] + 1
        raise ValueError(f"{where}, line {lines[k]}: time {float(time[k])!r} does not increase "
                         f"(previous {float(time[k - 1])!r})")
    dt = float(np.median(step))
    bad = np.flatnonzero(np.abs(step - dt) > 0.01 * dt)
    if bad.size:
        k = bad[0] + 1
        raise ValueError(f"{where}, line {lines[k]}: time step {step[k - 1]:.6g} s differs from the "
                         f"record's {dt:.6g} s by more than 1 % (time must be uniformly sampled)")
    return dt


def read_record(path, columns: dict | None = None, n_links: int = 2) -> Record:
    """Read and check the record at ``path`` (see the module's docstring for the format)."""
    if isinstance(n_links, bool) or not isinstance(n_links, int) or n_links < 1:
        raise ValueError(f"n_links = {n_links!r} is invalid: expected an integer ≥ 1")
    columns = _checked_columns({} if columns is None else columns)
    where = f"record '{path}'"
    rows, empty = _lines(path)
    if not rows:
        raise ValueError(f"{where} is empty" if empty else f"{where} has no header line")
    (hline, header), rows = rows[0], rows[1:]
    _header(where, hline, header)
    chosen = _select(where, header, columns, n_links)
    if not rows:
        raise ValueError(f"{where}, line {hline}: a header with no data rows after it")
    values = _values(where, rows, header, chosen)
    dt = _sample_period(where, values["time"], np.array([line for line, _ in rows]))
    outputs = {k: v for k, v in values.items() if k not in ("time", "u")}
    return Record(str(path), values["time"], values["u"], outputs, dt)


def _names(records) -> str:
    files = [r.file for r in records]
    return ", ".join(files[:3]) + (f", … ({len(files)} records)" if len(files) > 3 else "")


def check_records(records, n_parameters: int, slowest_period: float | None = None) -> None:
    """Refuse records that cannot identify ``n_parameters`` parameters: no records, a record
    without ``x``, fewer output samples in all (rows × outputs, summed over the records) than
    parameters, or a record shorter than ``slowest_period`` (s, the slowest mode's period)."""
    records = list(records)
    if not records:
        raise ValueError("no records given: at least one record is needed")
    if isinstance(n_parameters, bool) or not isinstance(n_parameters, int) or n_parameters < 0:
        raise ValueError(f"n_parameters = {n_parameters!r} is invalid: expected an integer ≥ 0")
    if slowest_period is not None and not (math.isfinite(slowest_period) and slowest_period > 0):
        raise ValueError(f"slowest_period = {slowest_period!r} is invalid: expected a positive number of s")
    for r in records:
        if "x" not in r.outputs:
            raise ValueError(f"record '{r.file}' has no output 'x' (every record needs the cart position x)")
        span = float(r.time[-1] - r.time[0])
        if slowest_period is not None and span < slowest_period:
            raise ValueError(f"record '{r.file}' lasts {span:.3g} s, shorter than one period of the "
                             f"plant's slowest mode ({slowest_period:.3g} s): record for longer")
        if np.ptp(r.u) == 0 and all(np.ptp(y) == 0 for y in r.outputs.values()):
            raise ValueError(f"record '{r.file}' holds no excitation: its force and every output are constant, "
                             f"so it determines nothing")
    samples = sum(len(r.time) * len(r.outputs) for r in records)
    if samples < n_parameters:
        raise ValueError(f"the records ({_names(records)}) hold {samples} output samples in all "
                         f"(rows × outputs), fewer than the {n_parameters} parameters to identify: "
                         "record for longer or measure more outputs")


def _ordered_outputs(outputs: dict) -> list[str]:
    """The output names in the order x, theta1, theta2, …; anything else refused."""
    for name in outputs:
        if name != "x" and not _THETA.fullmatch(str(name)):
            raise ValueError(f"write_record: output '{name}' is not x or thetaI")
    if "x" not in outputs:
        raise ValueError("write_record: outputs need 'x' (the cart position)")
    return sorted(outputs, key=lambda n: 0 if n == "x" else int(n[len("theta"):]))


def write_record(path, time, u, outputs: dict, comments=(), extra: dict | None = None) -> None:
    """Write a record atomically that `read_record` reads back bit for bit: the comment lines
    (``# …``, one per line of each comment) first, then the header ``time,u,x,theta1,…``
    followed by the ``extra`` columns (NAME → values, which `read_record` ignores), then one
    row per sample, numbers as ``%.17g``."""
    names = _ordered_outputs(outputs) + list(extra or {})
    everything = {**outputs, **(extra or {})}
    cols = [np.asarray(time, float), np.asarray(u, float)] + [np.asarray(everything[n], float) for n in names]
    for name, c in zip(["time", "u"] + names, cols):
        if c.ndim != 1 or c.shape != cols[0].shape:
            raise ValueError(f"write_record: '{name}' has shape {c.shape}, expected ({cols[0].size},)")
        if not np.all(np.isfinite(c)):
            raise ValueError(f"write_record: '{name}' holds values that are not finite")
    lines = [f"# {line}".rstrip() for c in comments for line in str(c).split("\n")]
    lines.append(",".join(["time", "u"] + names))
    lines += [",".join(_NUMBER % v for v in row) for row in zip(*(c.tolist() for c in cols))]
    write_text_atomic(path, "\n".join(lines) + "\n")
