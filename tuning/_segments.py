"""Records cut into shooting segments: the arrays the identification's model and solver read.

Every record is cut into segments of ``length`` samples (the last one padded and masked). A
segment starts from a state of its own, a parameter of the fit; the continuity of consecutive
segments is a constraint (multiple shooting), and the first segment of a record starts from
rest or from an estimated state.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

import jflex


class Segments(NamedTuple):
    """``u`` (S, L) the held force, ``y`` (S, L, ny) the measured outputs, ``mask`` (S, L, ny)
    1 where a sample of that output exists; ``record`` (S,) the record of each segment;
    ``first`` (S,) bool, a record's first segment; ``nxt`` (S,) the next segment's index or −1;
    ``outputs`` the names of the ny outputs, ``state_index`` (ny,) the state each measures;
    ``start`` (S,) the first sample of each segment in its record."""

    u: np.ndarray
    y: np.ndarray
    mask: np.ndarray
    record: np.ndarray
    first: np.ndarray
    nxt: np.ndarray
    outputs: list
    state_index: np.ndarray
    start: np.ndarray


def segment_length(records, seconds: float) -> int:
    """Samples per segment for segments of about ``seconds`` (0: one segment per record)."""
    longest = max(r.time.size for r in records)
    if seconds <= 0:
        return longest
    return int(min(longest, max(8, round(seconds / records[0].sample_period))))


def cut(records, n_links: int, length: int) -> Segments:
    names = [n for n in jflex.output_names(n_links) if any(n in r.outputs for r in records)]
    ny = len(names)
    rows = {k: [] for k in ("u", "y", "mask", "record", "first", "nxt", "start")}
    for i, r in enumerate(records):
        K = r.time.size
        count = -(-K // length)
        for s in range(count):
            lo, hi = s * length, min(K, (s + 1) * length)
            u, y, mask = np.zeros(length), np.zeros((length, ny)), np.zeros((length, ny))
            u[:hi - lo] = r.u[lo:hi]
            for j, name in enumerate(names):
                if name in r.outputs:
                    y[:hi - lo, j] = r.outputs[name][lo:hi]
                    mask[:hi - lo, j] = 1.0
            base = len(rows["u"])
            for key, v in (("u", u), ("y", y), ("mask", mask), ("record", i), ("first", s == 0),
                           ("nxt", base + 1 if s + 1 < count else -1), ("start", lo)):
                rows[key].append(v)
    index = np.array([0 if n == "x" else int(n[5:]) for n in names])
    return Segments(np.stack(rows["u"]), np.stack(rows["y"]), np.stack(rows["mask"]), np.array(rows["record"]),
                    np.array(rows["first"]), np.array(rows["nxt"]), names, index, np.array(rows["start"]))


def initial_states(seg: Segments, n_dof: int, period: float) -> np.ndarray:
    """(S, 2n) starting states from the data: each measured coordinate at the segment's first
    sample, its rate from a least-squares line through the first few samples; 0 elsewhere."""
    X = np.zeros((seg.u.shape[0], 2 * n_dof))
    w = min(9, seg.u.shape[1])
    t = np.arange(w) * period
    for j, idx in enumerate(seg.state_index):
        ys = seg.y[:, :w, j]
        slope = ((t - t.mean()) @ (ys - ys.mean(axis=1, keepdims=True)).T) / np.sum((t - t.mean()) ** 2)
        X[:, idx] = ys.mean(axis=1) - slope * t.mean()
        X[:, n_dof + idx] = slope
    return X


def subset(seg: Segments, keep: np.ndarray) -> Segments:
    """The segments ``keep`` (indices into ``seg``, in order), each ``nxt`` pointing into the
    subset, or −1 where the next segment is not in it."""
    new_index = -np.ones(seg.u.shape[0], dtype=int)
    new_index[keep] = np.arange(keep.size)
    nxt = np.where(seg.nxt[keep] >= 0, new_index[np.maximum(seg.nxt[keep], 0)], -1)
    return seg._replace(u=seg.u[keep], y=seg.y[keep], mask=seg.mask[keep], record=seg.record[keep],
                        first=seg.first[keep], nxt=nxt, start=seg.start[keep])


def truncated(seg: Segments, samples: int) -> tuple[Segments, np.ndarray]:
    """The segments that start within the first ``samples`` of their record, and their indices
    in ``seg`` (a horizon of the continuation in `tuning._output_error.identify`)."""
    keep = np.nonzero(seg.start < samples)[0]
    return subset(seg, keep), keep
