"""Identification inputs: the force ``u(t)`` (N) to drive the cart with while recording, in NumPy,
deterministic (a PRBS is seeded; the chirp and the multisine do not depend on the seed).

``excitation(signal, duration, sample_rate, amplitude, band, seed)`` gives ``(t, u)`` with
``K = round(duration · sample_rate)`` samples at ``t_k = k / sample_rate`` and ``|u| ≤ amplitude``:

- ``prbs``: a maximal-length pseudo-random binary sequence of ±amplitude, each bit held for
  ``hold = max(1, floor(sample_rate / (2.5 · band_high)))`` samples: the rule of thumb that a PRBS
  clocked at about 2.5 × the highest frequency of interest keeps its power nearly flat up to
  there (its spectrum falls to half its low-frequency level near 0.44 × the clock rate);
- ``chirp``: a linear sweep from ``band_low`` at the first sample to ``band_high`` at the last,
  under a 5 % cosine taper at both ends (it starts and ends at 0);
- ``multisine``: a Schroeder-phased sum of equal cosines on the lines ``k / (K / sample_rate)``
  (``k / duration`` when ``duration · sample_rate`` is whole) within the band, at most 200 lines
  (evenly thinned if more), scaled so ``max |u| = amplitude``. It is periodic in the record, so
  its spectrum holds nothing outside the band.

Bad arguments raise a one-line ``ValueError`` naming the CLI flag (``--signal``, ``--duration``,
``--sample-rate``, ``--amplitude``, ``--band``, ``--seed``).
"""

from __future__ import annotations

import math

import numpy as np

SIGNALS = ("prbs", "chirp", "multisine")
MAX_SAMPLES = 100_000_000
MAX_LINES = 200
TAPER = 0.05

# Primitive polynomials over GF(2), x^n + x^a + … + 1 written (n, a, …): an LFSR of length n with
# these taps runs through all 2^n − 1 non-zero states (a maximal-length sequence).
LFSR_TAPS = {
    10: (10, 7), 11: (11, 9), 12: (12, 11, 10, 4), 13: (13, 12, 11, 8), 14: (14, 13, 12, 2),
    15: (15, 14), 16: (16, 15, 13, 4), 17: (17, 14), 18: (18, 11), 19: (19, 18, 17, 14),
    20: (20, 17), 21: (21, 19), 22: (22, 21), 23: (23, 18), 24: (24, 23, 22, 17), 25: (25, 22),
    26: (26, 6, 2, 1), 27: (27, 5, 2, 1), 28: (28, 25), 29: (29, 27), 30: (30, 6, 4, 1),
    31: (31, 28), 32: (32, 22, 2, 1),
}


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _positive(value, flag: str, unit: str) -> float:
    if not _is_number(value) or not math.isfinite(value) or value <= 0:
        shown = f"{value:g}" if _is_number(value) else repr(value)
        raise ValueError(f"{flag} {shown} is invalid: expected a positive finite number ({unit})")
    return float(value)


def parse_band(text: str) -> tuple[float, float]:
    """``"LOW:HIGH"`` (Hz) as ``(low, high)``: finite, ``0 ≤ low < high``."""
    parts = str(text).split(":")
    try:
        low, high = (float(p) for p in parts) if len(parts) == 2 else (None, None)
    except ValueError:
        low = high = None
    if low is None or not (math.isfinite(low) and math.isfinite(high)):
        raise ValueError(f"--band {text} is invalid: expected LOW:HIGH in Hz, like 0.1:20")
    if not 0 <= low < high:
        raise ValueError(f"--band {text} is invalid: expected 0 ≤ LOW < HIGH (Hz)")
    return low, high


def _checked(signal, duration, sample_rate, amplitude, band, seed) -> tuple:
    """The arguments checked; returns ``(duration, sample_rate, amplitude, low, high, K)``."""
    if not isinstance(signal, str) or signal not in SIGNALS:
        raise ValueError(f"--signal {signal!r} is invalid: one of {', '.join(SIGNALS)} is accepted")
    duration = _positive(duration, "--duration", "s")
    sample_rate = _positive(sample_rate, "--sample-rate", "Hz")
    amplitude = _positive(amplitude, "--amplitude", "N")
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"--seed {seed!r} is invalid: expected an integer ≥ 0")
    ok = isinstance(band, (tuple, list)) and len(band) == 2 and all(_is_number(b) for b in band)
    shown = f"{band[0]:g}:{band[1]:g}" if ok else repr(band)
    if not ok or not (math.isfinite(band[0]) and math.isfinite(band[1]) and 0 <= band[0] < band[1]):
        raise ValueError(f"--band {shown} is invalid: expected LOW:HIGH in Hz with 0 ≤ LOW < HIGH")
    if band[1] > sample_rate / 2:
        raise ValueError(f"--band {shown} is invalid: the band must lie within 0 … {sample_rate / 2:g} Hz "
                         "(half the sample rate)")
    k = duration * sample_rate
    if k > MAX_SAMPLES:
        raise ValueError(f"--duration {duration:g} is invalid: at --sample-rate {sample_rate:g} it gives "
                         f"{k:.3g} samples, more than {MAX_SAMPLES:,}")
    if round(k) < 2:
        raise ValueError(f"--duration {duration:g} is invalid: at --sample-rate {sample_rate:g} it gives "
                         f"{round(k)} sample(s), at least 2 are needed")
    if signal == "prbs" and 2.5 * band[1] * duration < 1:
        raise ValueError(f"--band {shown} is invalid: a PRBS bit lasts 1 / (2.5 HIGH) = {1 / (2.5 * band[1]):.3g} s, "
                         f"longer than --duration {duration:g} s, so the record would be one constant force")
    return duration, sample_rate, amplitude, float(band[0]), float(band[1]), int(round(k))


def lfsr_bits(n: int, state, count: int) -> np.ndarray:
    """``count`` bits (uint8) of the maximal-length sequence of the length-``n`` LFSR
    (`LFSR_TAPS`) whose first ``n`` bits are ``state`` (not all zero).

    The bits obey ``a[m] = a[m - n] ⊕ ⊕_j a[m - n + j]`` (j the taps below n). In GF(2) a
    recurrence with lags L also holds with lags 2L, so once 2·max(L) bits exist the lags double
    and so does the block of bits made by one vectorised step: O(count) work, few NumPy calls."""
    lags = np.array([n] + [n - j for j in LFSR_TAPS[n][1:]])
    a = np.zeros(max(count, n), np.uint8)
    a[:n] = state
    m = n
    while m < count:
        if m >= 2 * lags.max():
            lags = 2 * lags
        block = min(int(lags.min()), count - m)
        new = np.zeros(block, np.uint8)
        for lag in lags:
            new ^= a[m - lag:m - lag + block]
        a[m:m + block] = new
        m += block
    return a[:count]


def prbs_hold(sample_rate: float, high: float) -> int:
    """Samples each PRBS bit is held: ``max(1, floor(sample_rate / (2.5 · high)))``."""
    return max(1, math.floor(sample_rate / (2.5 * high) + 1e-9))


def _prbs(k: int, sample_rate: float, high: float, seed: int) -> np.ndarray:
    hold = prbs_hold(sample_rate, high)
    chips = -(-k // hold)
    n = next((n for n in LFSR_TAPS if 2**n - 1 >= chips), max(LFSR_TAPS))
    state = np.random.default_rng(seed).integers(0, 2, n).astype(np.uint8)
    if not state.any():
        state[0] = 1
    bits = lfsr_bits(n, state, chips)
    return np.repeat(2.0 * bits - 1.0, hold)[:k]


def _chirp(t: np.ndarray, low: float, high: float) -> np.ndarray:
    span = t[-1]
    u = np.sin(2 * np.pi * (low * t + (high - low) * t**2 / (2 * span)))
    taper = max(1, round(TAPER * t.size))
    w = 0.5 * (1 - np.cos(np.pi * np.arange(taper) / taper))
    u[:taper] *= w
    u[t.size - taper:] *= w[::-1]
    return u


def multisine_lines(k: int, sample_rate: float, low: float, high: float) -> np.ndarray:
    """The multisine's line indices (line j is at ``j · sample_rate / k`` Hz): those in
    ``[low, high]`` but 0 (no constant force), evenly thinned to at most `MAX_LINES`."""
    period = k / sample_rate
    lines = np.arange(max(1, math.ceil(low * period - 1e-9)), math.floor(high * period + 1e-9) + 1)
    lines = lines[lines <= k // 2]
    if lines.size > MAX_LINES:
        lines = lines[np.unique(np.round(np.linspace(0, lines.size - 1, MAX_LINES)).astype(int))]
    return lines


def _multisine(k: int, sample_rate: float, low: float, high: float, band_text: str) -> np.ndarray:
    lines = multisine_lines(k, sample_rate, low, high)
    if lines.size == 0:
        raise ValueError(f"--band {band_text} is invalid: it holds no multisine line (the lines are "
                         f"{sample_rate / k:g} Hz apart): widen the band or lengthen --duration")
    m = np.arange(1, lines.size + 1)
    spectrum = np.zeros(k // 2 + 1, complex)
    spectrum[lines] = np.exp(-1j * np.pi * m * (m - 1) / lines.size)   # Schroeder's phases
    u = np.fft.irfft(spectrum, n=k)
    return u / np.max(np.abs(u))


def excitation(signal: str, duration: float, sample_rate: float, amplitude: float,
               band: tuple[float, float], seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``(t, u)``: the identification input ``signal`` (one of `SIGNALS`, see the module's
    docstring), ``K = round(duration · sample_rate)`` samples at ``t_k = k / sample_rate`` (s),
    ``|u| ≤ amplitude`` (N), its power in ``band = (low, high)`` (Hz). Only ``prbs`` uses ``seed``
    (its LFSR's initial state is drawn by ``numpy.random.default_rng(seed)``)."""
    _, sample_rate, amplitude, low, high, k = _checked(signal, duration, sample_rate, amplitude, band, seed)
    t = np.arange(k) / sample_rate
    if signal == "prbs":
        u = _prbs(k, sample_rate, high, int(seed))
    elif signal == "chirp":
        u = _chirp(t, low, high)
    else:
        u = _multisine(k, sample_rate, low, high, f"{low:g}:{high:g}")
    return t, amplitude * u
