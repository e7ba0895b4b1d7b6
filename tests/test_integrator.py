"""The exponential AB2-PEC integrator against a tight DOP853 integration: observed order of
convergence of the final state, fitted over a range of steps."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

import jflex
from jflex.simulation._scipy_reference import reference_rollout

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


def test_the_rollouts_parts_stepped_by_hand_give_the_rollouts_metrics(paper):
    """`jflex.simulation._rollout.parts` and `step_of` are what `benchmarks/roofline.py` compiles alone: 12
    steps of them from the first carry, past the shaper's first impulse (the kick inside a
    step), give the rollout's own state and metrics (one sequence of the same operations, so
    equal to the last bit save XLA's fusion of the checkpointed blocks: 1e-14 relative)."""
    from jflex.simulation._impulses import block_inputs
    from jflex.simulation._integrator import StepInputs
    from jflex.simulation._rollout import parts, step_of

    cfg, plant, model, d = paper
    ref, obs = jflex.case_inputs(d, "two_mode", 1.0, model)
    opts, dt, n = jflex.default_options(2), 1e-3, 12
    # two half impulses, the second between grid points 5 and 6
    ref = dataclasses.replace(ref, shaper=jflex.shaping.Shaper(jnp.array([0.5, 0.5]), jnp.array([0.0, 5.7e-3])))
    s = parts(plant, d, ref, opts, t_final=n * dt, dt=dt, observer=obs)
    kicks, dus = block_inputs(s.imp, s.carry0.state.k, n)
    assert float(np.max(np.abs(np.asarray(kicks)))) > 0, "no impulse inside the 12 steps"
    carry = s.carry0
    for i in range(n):
        carry = step_of(s, carry, StepInputs(s.nus[i], s.nus[i + 1], kicks[i], dus[i]))
    fields = {}
    for k, a in s.accs.items():
        fields.update(a.finalize(carry.metrics[k], carry.state))
    m, tr = jflex.rollout_jit(plant, d, ref, opts, t_final=n * dt, dt=dt, observer=obs, save_every=n)
    np.testing.assert_allclose(np.asarray(carry.state.z[:plant.n_dof]), np.asarray(tr.q[-1]), rtol=1e-14)
    for name, value in fields.items():
        np.testing.assert_allclose(np.asarray(value), np.asarray(getattr(m, name)), rtol=1e-14, err_msg=name)


def test_the_loop_without_its_metrics_runs_the_same_states(paper):
    """`jflex.simulation._rollout.only_metrics`: the benchmarks' floor (the loop with no accumulator but
    the divergence flag, `run` of it) integrates the same states as the whole rollout — the
    metrics only read the states — over 40 steps past both impulses of a shaped step (equal
    but for XLA's fusion of different programs: 1e-14 relative), and keeps only that metric."""
    from jflex.simulation._rollout import only_metrics, parts, run

    cfg, plant, model, d = paper
    ref, obs = jflex.case_inputs(d, "two_mode", 1.0, model)
    opts, dt, n = jflex.default_options(2), 1e-3, 40
    ref = dataclasses.replace(ref, shaper=jflex.shaping.Shaper(jnp.array([0.5, 0.5]), jnp.array([0.0, 5.7e-3])))
    s = only_metrics(parts(plant, d, ref, opts, t_final=n * dt, dt=dt, observer=obs), ("divergence",))
    assert set(s.accs) == {"divergence"} and set(s.carry0.metrics) == {"divergence"}
    last = run(s)[0]
    m, tr = jflex.rollout_jit(plant, d, ref, opts, t_final=n * dt, dt=dt, observer=obs, save_every=n)
    np.testing.assert_allclose(np.asarray(last.state.z[:plant.n_dof]), np.asarray(tr.q[-1]), rtol=1e-14)
    np.testing.assert_allclose(np.asarray(last.state.u), np.asarray(tr.u[-1]), rtol=1e-14)
    assert float(last.metrics["divergence"]) == float(m.t_diverged) == float("inf")


def test_impulses_on_the_grid_share_one_exponential_and_keep_their_derivatives(paper):
    """`_impulses._gamma_b`: an impulse on the grid (τ = h, as every padding impulse is) takes
    γ(h) = ∫₀^h e^{Ls} ds b from one shared exponential, with dγ/dτ = e^{Lh} b, instead of its
    own. Against SciPy's ``expm`` of the augmented matrix (the value) and of L (the derivative
    in τ), and the reverse-mode derivative with respect to L against the impulse's own
    exponential (the branch taken off the grid)."""
    import jax
    import scipy.linalg

    from jflex.simulation._impulses import _gamma_b
    from jflex.simulation._rollout import parts

    cfg, plant, model, d = paper
    ref, obs = jflex.case_inputs(d, "two_mode", 1.0, model)
    h = 1e-3
    loop = parts(plant, d, ref, jflex.default_options(2), t_final=4 * h, dt=h, observer=obs).loop
    L, b = np.asarray(loop.L), np.asarray(loop.b)
    nz = L.shape[0]
    taus = jnp.array([h, 0.3 * h, h])
    on, off = jnp.array([True, False, True]), jnp.array([False, False, False])
    aug = np.zeros((nz + 1, nz + 1))
    aug[:nz, :nz], aug[:nz, nz] = L, b
    exact = np.stack([scipy.linalg.expm(aug * float(t))[:nz, nz] for t in taus])
    scale = np.max(np.abs(exact))
    np.testing.assert_allclose(np.asarray(_gamma_b(loop.L, loop.b, taus, on, h)), exact, rtol=0, atol=1e-14 * scale)
    rate = jax.jacrev(lambda t: _gamma_b(loop.L, loop.b, t, on, h))(taus)
    np.testing.assert_allclose(np.asarray(rate[0, :, 0]), scipy.linalg.expm(L * h) @ b, rtol=1e-12)
    dL_on = jax.grad(lambda M: jnp.sum(_gamma_b(M, loop.b, taus, on, h) ** 2))(loop.L)
    dL_off = jax.grad(lambda M: jnp.sum(_gamma_b(M, loop.b, taus, off, h) ** 2))(loop.L)
    np.testing.assert_allclose(np.asarray(dL_on), np.asarray(dL_off), rtol=1e-10, atol=1e-12 * float(jnp.max(jnp.abs(dL_off))))
