"""Gradient design of robust shapers (issue 5, `jflex.shaping`): the constraint holds on
an independent dense grid, the duration beats the best known value, and bad input is refused."""

import numpy as np
import pytest

import jflex
from jflex.shaping import insensitivity_band, two_hump_ei
from jflex.shaping import shortest_shaper, widest_band


def test_shortest_shaper_meets_its_band_and_the_best_known_duration():
    w0 = 2 * np.pi                          # one period = 1 s
    r = shortest_shaper([(w0, 0.0)], [(0.9, 1.1)], 0.05, starts=16, iters=400)
    A, t = np.asarray(r.shaper.amplitudes), np.asarray(r.shaper.times)
    assert np.all(A >= 0) and abs(A.sum() - 1) < 1e-12 and t[0] == 0.0
    # independent check on a grid other than the designer's (10001 points, band edges included)
    V = np.asarray(jflex.residual_vibration(r.shaper, w0 * np.linspace(0.9, 1.1, 10001), 0.0))
    assert V.max() <= 0.05 * (1 + 1e-6)
    assert r.duration <= 0.888               # issue 5: best known 0.888 periods at width 0.2
    assert r.duration < float(jflex.zvd(w0, 0.0).times.max())   # shorter than ZVD (1 period)


def test_damped_mode_design_verifies():
    r = shortest_shaper([(5.0, 0.1)], [(0.85, 1.15)], 0.02, starts=8, iters=300)
    V = np.asarray(jflex.residual_vibration(r.shaper, 5.0 * np.linspace(0.85, 1.15, 10001), 0.1))
    assert V.max() <= 0.02 * (1 + 1e-6)


def test_widest_band_at_one_and_a_half_periods_reaches_the_two_hump_ei():
    w0 = 2 * np.pi
    w, r = widest_band((w0, 0.0), 1.5, 0.05, starts=16, iters=400)
    V = np.asarray(jflex.residual_vibration(r.shaper, w0 * np.linspace(1 - w / 2, 1 + w / 2, 10001), 0.0))
    assert V.max() <= 0.05 * (1 + 1e-6) and float(r.shaper.times.max()) <= 1.5 + 1e-12
    # the two-hump EI is one shaper of 1.5 periods: its band (0.72454 wide) is the one to reach
    lo, hi = insensitivity_band(two_hump_ei(w0, 0.0), w0, 0.0, 0.05)
    assert w >= (hi - lo) - 2e-4


@pytest.mark.parametrize("argv,expected", [
    (["--mode", "3,0.1", "--band", "1.2:1.1"], "--band '1.2:1.1'"),
    (["--mode", "3,1.2", "--band", "0.9:1.1"], "--mode '3,1.2'"),
    (["--mode=-3,0.1", "--band", "0.9:1.1"], "--mode '-3,0.1'"),
    (["--mode", "3,0.1", "--band", "0:1.1"], "--band '0:1.1'"),      # a band down to ω = 0: refused as given
    (["--mode", "3,0.1", "--band", "0.9:1.1", "--vtol", "1.5"], "vtol"),
    (["--mode", "3,0.1"], "one --band"),
    (["--mode", "3,0.1", "--band", "0.9-1.1"], "malformed"),
    (["--mode", "3,0.0", "--band", "0.02:40", "--vtol", "0.001", "--starts", "4"], "infeasible"),
])
def test_bad_robust_input_is_one_line(argv, expected, cli_error):
    assert expected in cli_error(["shaper", "robust", *argv])
