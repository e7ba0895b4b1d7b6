"""Stability margins of the paper's loop, broken at the plant input: equal to python-control's
`margin` and `disk_margins` on a loop built here, independently, from A, B, K and the observer's
L, F, G, H; the full-state loop keeps LQR's 60°; the delay margin is where a delayed loop (Padé)
turns unstable."""

import control as ct
import numpy as np
import pytest

import jflex


@pytest.fixture(scope="module")
def loops(paper):
    cfg, plant, model, d = paper
    A, B = np.asarray(model.A), np.asarray(model.B).reshape(-1, 1)
    K = np.asarray(d.K)
    Lg, F, G, H = (np.asarray(v) for v in d.observer)
    # the controller from y to u, written out: x̂ = (y, L y + w), u = −K x̂, ẇ = F w + G y + H u
    Ku = K[1:].reshape(1, -1)
    Ac = F - H.reshape(-1, 1) @ Ku
    Bc = G.reshape(-1, 1) - H.reshape(-1, 1) * (K[0] + Ku @ Lg.reshape(-1, 1))
    Cc, Dc = -Ku, -(K[0] + Ku @ Lg.reshape(-1, 1))
    P = ct.ss(A, B, np.eye(1, A.shape[0]), 0.0)
    Ky = ct.ss(Ac, Bc, Cc, Dc)
    indep = {"observer": -Ky * P, "state_feedback": ct.ss(A, B, K.reshape(1, -1), 0.0)}
    return d, model, jflex.margins(d, model), indep


@pytest.mark.parametrize("loop", ["observer", "state_feedback"])
def test_margins_equal_control(loops, loop):
    d, model, m, indep = loops
    gm, pm, wcg, wcp = ct.margin(indep[loop])
    mine = m[loop]
    assert mine["phase_margin_deg"] == pytest.approx(pm, rel=1e-6)
    assert mine["crossover_rad_s"] == pytest.approx(wcp, rel=1e-6)
    if loop == "state_feedback":
        # LQR: no gain margin upward. control's search lands on the undamped plant mode (an
        # open-loop pole on the imaginary axis, |L| = 1e13 there) and reports 1/|L| = 5.6e-14;
        # that is the pole, not a phase crossover (the Nyquist contour passes around it)
        assert mine["gain_margin_db"] == np.inf
        poles = np.linalg.eigvals(np.asarray(model.A))
        assert np.isinf(gm) or np.min(np.abs(np.abs(poles.imag) - wcg)) < 1e-6 * wcg
    else:
        assert mine["gain_margin_db"] == pytest.approx(20 * np.log10(gm), rel=1e-6)
        assert mine["phase_crossover_rad_s"] == pytest.approx(wcg, rel=1e-6)
    # the disk margin on a grid dense around its worst frequency
    w0 = np.logspace(-2, 4, 20001)
    dm = ct.disk_margins(indep[loop], w0, returnall=True)[0]
    i = int(np.argmin(dm))
    fine = np.linspace(w0[max(i - 2, 0)], w0[i + 2], 20001)
    assert mine["disk_margin"] == pytest.approx(float(ct.disk_margins(indep[loop], fine)[0]), rel=1e-6)


def test_the_state_feedback_loop_keeps_lqr_margins(loops):
    _, _, m, _ = loops
    sf, ob = m["state_feedback"], m["observer"]
    assert sf["phase_margin_deg"] >= 60.0 and sf["gain_margin_db"] == np.inf
    assert ob["phase_margin_deg"] < sf["phase_margin_deg"] and ob["disk_margin"] < sf["disk_margin"]


def test_the_delay_margin_is_where_a_delayed_loop_turns_unstable(loops):
    d, model, m, indep = loops
    tau = m["observer"]["delay_margin_s"]
    assert 0 < tau < np.inf

    def stable(delay):
        num, den = ct.pade(delay, 8)
        cl = ct.feedback(indep["observer"] * ct.tf(num, den), 1)
        return np.max(np.real(ct.poles(cl))) < 0

    assert stable(0.9 * tau) and not stable(1.1 * tau)
