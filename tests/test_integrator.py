"""The exponential AB2-PEC integrator against a tight DOP853 integration: observed order of
convergence of the final state, fitted over a range of steps."""

import numpy as np
import pytest

import jflex
from jflex._scipy_reference import reference_rollout

T = 0.6                                   # s: past the two-mode shaper's second impulse (0.535 s)
STEPS = (2e-3, 1e-3, 5e-4)                # s


def _errors(paper, case):
    """Relative final-state error (max over the plant's states) at each of `STEPS`."""
    cfg, plant, model, d = paper
    ref, obs = jflex.case_inputs(d, case, 1.0, model)
    exact = reference_rollout(plant, d, ref, t_final=T, observer=obs)["z_final"][:2 * plant.n_dof]
    errors = []
    for h in STEPS:
        _, tr = jflex.rollout_jit(plant, d, ref, jflex.default_options(2), t_final=T, dt=h, observer=obs,
                                  save_every=int(round(T / h)))
        assert float(tr.t[-1]) == pytest.approx(T, abs=1e-12)
        x = np.concatenate([np.asarray(tr.q[-1]), np.asarray(tr.dq[-1])])
        errors.append(np.max(np.abs(x - exact)) / np.max(np.abs(exact)))
    return np.asarray(errors)


def _order(errors):
    return np.polyfit(np.log(STEPS), np.log(errors), 1)[0]


def test_second_order_when_the_input_is_smooth_between_steps(paper):
    """Unshaped (the step at t = 0, on the grid): AB2 with a trapezoidal corrector is second
    order. Measured 3.6e-4, 9.3e-5, 2.3e-5: fitted slope 1.96, the error's ratio per halving
    3.8 and 4.0 (a 4 ms step, 1.2e-3, is not yet asymptotic: ratio 3.4). DOP853 at rtol 1e-10
    agrees with rtol 1e-12 to 1e-9 relative, far below the smallest error here."""
    errors = _errors(paper, "unshaped")
    assert 1.8 < _order(errors) < 2.2, errors
    assert 3.8 < errors[-2] / errors[-1] < 4.2, errors      # the finest halving: 2² within 5 %
    assert errors[-1] < 5e-5


def test_at_least_first_order_with_impulses_between_grid_points(paper):
    """Two-mode shaping: an impulse inside a step makes the nonlinear remainder jump there; the
    linear part of the jump is integrated exactly, but AB2 takes the remainder's jump to first
    order, once per impulse, so the error falls at least as h and, with where the impulses fall
    in their steps changing with h, not smoothly (measured 1.2e-5, 1.5e-6, 1.3e-6: fitted slope
    1.6), far below the unshaped loop's."""
    errors = _errors(paper, "two_mode")
    assert _order(errors) > 1.0, errors
    assert np.all(np.diff(errors) < 0) and errors[-1] < 5e-6
