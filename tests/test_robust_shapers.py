"""MZV and the EI family: their defining conditions, bands, durations and the CLI."""

import json

import jax
import numpy as np
import pytest

from jflex.shaping import ei_family, insensitivity_band, mzv
from jflex.shaping import residual_vibration, zvdd
from jflex.cli import main

W = 3.0


def v(s, r, zeta):
    return np.asarray(residual_vibration(s, np.asarray(r) * W, zeta))


def local_extrema(s, zeta, kind):
    r = np.linspace(0.3, 3.0, 54001)
    V = v(s, r, zeta)
    i = np.arange(1, r.size - 1)
    pick = (V[i] > V[i - 1]) & (V[i] >= V[i + 1]) if kind == "max" else (V[i] < V[i - 1]) & (V[i] <= V[i + 1])
    return r[i[pick]], V[i[pick]]


@pytest.mark.parametrize("kind,zetas", [("ei", [0.0, 0.15, 0.3]), ("2hump_ei", [0.0, 0.15, 0.3]),
                                        ("3hump_ei", [0.0, 0.12, 0.25, 0.3])])
def test_ei_family_meets_its_conditions(kind, zetas):
    for zeta in zetas:
        s = ei_family(kind, W, zeta, 0.05)
        A = np.asarray(s.amplitudes)
        assert abs(A.sum() - 1) < 1e-12 and np.all(A >= 0) and float(s.times[0]) == 0
        at_design = float(v(s, 1.0, zeta))
        if kind == "2hump_ei":
            assert at_design < 1e-9                                 # zero at the design point
        else:
            assert abs(at_design - 0.05) < 1e-9                     # a hump of height vtol there
            g = jax.grad(lambda r: residual_vibration(s, r * W, zeta))(1.0)
            assert abs(float(g)) < 1e-6
        humps_r, humps_v = local_extrema(s, zeta, "max")
        n_humps = {"ei": 1, "2hump_ei": 2, "3hump_ei": 3}[kind]
        near = np.sort(np.argsort(np.abs(humps_r - 1.0))[:n_humps])      # the humps around the design point
        np.testing.assert_allclose(humps_v[near], 0.05, atol=1e-5)       # grid max of a smooth hump
        zeros_r, zeros_v = local_extrema(s, zeta, "min")
        between = (zeros_r > humps_r[near][0]) & (zeros_r < humps_r[near][-1])
        assert between.sum() == n_humps - 1 and np.all(zeros_v[between] < 1e-4)   # zeros between the humps


@pytest.mark.parametrize("kind,width,periods", [("ei", 0.3995, 1.0), ("2hump_ei", 0.7245, 1.5), ("3hump_ei", 0.964, 2.0)])
def test_undamped_widths_and_durations(kind, width, periods):
    s = ei_family(kind, W, 0.0, 0.05)
    lo, hi = insensitivity_band(s, W, 0.0, 0.05)
    assert abs((hi - lo) - width) < 5e-4
    np.testing.assert_allclose(float(s.times[-1]) * W / (2 * np.pi), periods, rtol=1e-9)


def test_mzv_and_zvdd_leave_no_vibration():
    for zeta in (0.0, 0.3, 0.9):
        assert float(v(mzv(W, zeta), 1.0, zeta)) < 1e-12
        assert float(v(zvdd(W, zeta), 1.0, zeta)) < 1e-12


def test_robustness_is_bought_with_duration():
    widths = []
    for kind in ("ei", "2hump_ei", "3hump_ei"):
        s = ei_family(kind, W, 0.05, 0.05)
        lo, hi = insensitivity_band(s, W, 0.05, 0.05)
        widths.append((float(s.times[-1]), hi - lo))
    assert widths[0][0] < widths[1][0] < widths[2][0]
    assert widths[0][1] < widths[1][1] < widths[2][1]


def test_cli_shaper_json(tmp_path):
    out = tmp_path / "s.json"
    assert main(["shaper", "ei", "--omega-n", "10", "--zeta", "0.05", "--json", str(out), "--plot", str(tmp_path / "s.png")]) == 0
    res = json.loads(out.read_text())
    for key in ("amplitudes", "times", "duration", "max_vibration_in_band"):
        assert key in res
    assert res["max_vibration_in_band"] <= 0.05 + 1e-9 and res["duration"] == res["times"][-1]
    assert res["band_open_above"] is False


def test_cli_band_open_above(tmp_path):
    """A damped three-hump EI keeps V below vtol above its last hump: the band is reported open."""
    out = tmp_path / "s.json"
    assert main(["shaper", "3hump_ei", "--omega-n", "5", "--zeta", "0.3", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["band_open_above"] is True and res["band"][1] == 3.0
    r = np.linspace(res["band"][0], 3.0, 3001)
    s = ei_family("3hump_ei", 5.0, 0.3, 0.05)
    assert np.all(v(s, r * 5.0 / W, 0.3) <= 0.05 * (1 + 1e-9))


@pytest.mark.parametrize("args,word", [(["--omega-n", "0"], "--omega-n"), (["--omega-n", "1", "--zeta", "1.0"], "--zeta"),
                                       (["--omega-n", "1", "--zeta", "-0.1"], "--zeta"),
                                       (["--omega-n", "1", "--vtol", "0"], "--vtol")])
def test_cli_shaper_bad_input(cli_error, args, word):
    assert word in cli_error(["shaper", "ei", *args])
