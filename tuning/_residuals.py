"""The residual tests of a model on a record, as MATLAB's ``resid`` draws them: the residuals'
autocorrelation and their cross-correlation with the input, each against the 99 % band of
white noise, and the verdict that an output is explained (its residuals are white).

For ``N`` samples of white noise, the normalised correlation at each lag is about normal with
std ``1/√N``; the 99 % band is ``±2.576/√N``. Of ``LAGS`` = 25 lags, white noise leaves on
average 0.25 outside and more than ``MOST_OUTSIDE`` = 3 with probability about 1e-4: more
than that is a model that leaves structure in the residuals. Residuals at the arithmetic's
rounding (an exact record, no sensor noise: below `EXACT` of the measured output's spread) have
nothing left to explain, whatever their correlation.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

LAGS = 25
Z99 = 2.5758293035489004
MOST_OUTSIDE = 3
EXACT = 1e-9


class Correlations(NamedTuple):
    """``auto`` (LAGS + 1,) the residuals' normalised autocorrelation at lags 0 … LAGS, ``cross``
    (LAGS + 1,) their cross-correlation with the input at lags 0 … LAGS (the input leading),
    ``band`` the 99 % band's half-width, and the count of lags 1 … LAGS outside it of each
    (lag 0 of the cross-correlation counts too)."""

    auto: np.ndarray
    cross: np.ndarray
    band: float
    auto_outside: int
    cross_outside: int
    exact: bool = False

    @property
    def white(self) -> bool:
        return self.exact or self.auto_outside <= MOST_OUTSIDE


def _normalised(a, b, lags: int) -> np.ndarray:
    a, b = a - np.mean(a), b - np.mean(b)
    scale = np.sqrt(np.sum(a * a) * np.sum(b * b))
    if not scale > 0:
        return np.zeros(lags + 1)
    return np.array([np.sum(a[k:] * b[:a.size - k]) for k in range(lags + 1)]) / scale


def correlations(residual, u, measured=None) -> Correlations:
    """The `Correlations` of one output's ``residual`` (measured − model) and the input ``u``;
    with the ``measured`` output, whether the residuals are at rounding level (`EXACT`)."""
    residual, u = np.asarray(residual, dtype=float), np.asarray(u, dtype=float)
    auto, cross = _normalised(residual, residual, LAGS), _normalised(residual, u, LAGS)
    band = Z99 / np.sqrt(residual.size)
    exact = measured is not None and bool(np.sqrt(np.mean(residual**2)) <= EXACT * np.std(measured))
    return Correlations(auto, cross, float(band), int(np.sum(np.abs(auto[1:]) > band)),
                        int(np.sum(np.abs(cross) > band)), exact)


def share_outside(c: Correlations) -> tuple[float, float]:
    """The shares of the autocorrelation's lags 1 … LAGS and the cross-correlation's 0 … LAGS
    outside the band."""
    return c.auto_outside / LAGS, c.cross_outside / (LAGS + 1)
