"""The closed-loop rollout: nonlinear plant + hybrid controller + observer under ``lax.scan``.

**Integrator.** The closed loop is written ``ż = L z + b u_s(t) + b_ν ν + N(z, t)``: ``L`` is
the closed loop linearised at the upright rest point (plant, feedback and observer), ``u_s`` the
piecewise-constant part of the reference input (the shaped step through the gain), ``ν`` the
per-step measurement noise, and ``N`` the rest — the plant's nonlinearity, saturation and any
smooth reference. ``N`` is nonzero only in the accelerations and, through ``δu = u − u_lin``,
along the observer's input vector, so it is carried as ``n + 1`` numbers. The linear part is
integrated exactly (``e^{Lh}`` and the φ-functions from one matrix exponential per rollout) and
``N`` by an exponential Adams–Bashforth-2 predictor with a trapezoidal corrector evaluated at
the predicted state (PEC): **one** evaluation of the dynamics per step. The 639 rad/s structural
mode keeps its amplitude and phase at any step; the step is set by the small remainder and by
the peak search. Every Table IV cell is within 2.8·10⁻⁴ of a tight DOP853 integration at 1 ms
in every case (the predictor alone: 3.8·10⁻³ unshaped, from the remainder's resonant part).
Matrix–vector products are written as sums of columns (`matvec`) so XLA fuses each step into a
few loops over the batch.

**Shaper impulses between grid points.** The jump of ``u_s`` at an impulse time ``t_i`` inside
a step is integrated exactly, ``ΔU_i ∫_{t_i}^{t_k+h} e^{L(t_k+h−s)} b ds``, so results do not
depend on where the grid falls, and they are differentiable in ``t_i``.

**Failure as a value.** A state that becomes non-finite or leaves ``bound`` stops the rollout:
the state is frozen, ``diverged`` is set and ``t_diverged`` records when.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from ._design import Design
from ._linalg import balance, expm, expm_balanced
from ._linear import linearize
from ._metrics import Metrics, hermite_absmax, kinked_hermite_absmax, kinked_hermite_at, quintic_absmax
from ._plant import Plant, dynamics_constants, forward_dynamics, forward_dynamics_scalar, inverse_dynamics
from ._reference import STEP, Reference, command

SCALAR_DYNAMICS_MAX_LINKS = 5
# most squarings of the rollout's exponentials (`jflex._linalg.expm`, scaled by ‖A⁴‖^{1/4}):
# the paper's loop needs 1 at 1 ms and 2 at 2 ms; 40 covers matrices to ~10¹² (beyond, the
# exponential is NaN and the rollout reports itself diverged at its first step). The squarings
# run in a while loop: a batch pays those its worst member needs.
ROLLOUT_SQUARINGS = 40


class SimOptions(NamedTuple):
    """Real-world options of a rollout (a pytree of arrays).

    ``saturation`` (N, 0 = none), ``noise_std`` (m, per-step white noise on the measured cart
    position), ``noise_key`` (a ``jax.random`` key), ``initial_angles`` (N,) rad,
    ``bound`` (a state beyond it counts as diverged), ``settle_x_tol`` (m),
    ``settle_theta_tol`` (rad), ``residual_start`` (s), ``feedforward`` (1 = the inverse-
    dynamics feedforward of eq. (18) on, 0 = off), ``soft_rate`` (1/s) and ``soft_width``
    (relative to the tolerances) of the smooth settling time `Metrics.t_settle_soft`.
    """

    saturation: jnp.ndarray
    noise_std: jnp.ndarray
    noise_key: jnp.ndarray
    initial_angles: jnp.ndarray
    bound: jnp.ndarray
    settle_x_tol: jnp.ndarray
    settle_theta_tol: jnp.ndarray
    residual_start: jnp.ndarray
    feedforward: jnp.ndarray
    soft_rate: jnp.ndarray
    soft_width: jnp.ndarray


def default_options(n_links: int, **kw) -> SimOptions:
    base = dict(saturation=0.0, noise_std=0.0, noise_key=jax.random.PRNGKey(0),
                initial_angles=jnp.zeros(n_links), bound=1e3, settle_x_tol=0.01,
                settle_theta_tol=jnp.deg2rad(0.25), residual_start=5.0, feedforward=1.0,
                soft_rate=10.0, soft_width=0.1)
    base.update(kw)
    return SimOptions(**{k: (v if k == "noise_key" else jnp.asarray(v, dtype=float))
                         for k, v in base.items()})


class Trajectory(NamedTuple):
    """Saved samples: ``t`` (T,), ``q`` (T, n), ``dq`` (T, n), ``u`` (T,), ``x_hat`` (T, 2n),
    ``r`` (T,) the shaped cart reference."""

    t: jnp.ndarray
    q: jnp.ndarray
    dq: jnp.ndarray
    u: jnp.ndarray
    x_hat: jnp.ndarray
    r: jnp.ndarray


def _gamma_b(Lcl, b, taus):
    """``∫₀^τ e^{Ls} ds b`` for each τ of ``taus``, from exponentials of the augmented matrix
    ``[[L, b], [0, 0]] τ``, balanced once for all τ (scaling by τ leaves the balance unchanged)."""
    nz = Lcl.shape[0]
    # b enters scaled by a power of two near 1/max|b| (the zero last row leaves its column
    # outside the balancing, and a large column would cost squarings)
    beta = jnp.exp2(jnp.round(jnp.log2(lax.stop_gradient(jnp.max(jnp.abs(b))) + 1e-300)))
    aug = jnp.pad(jnp.concatenate([Lcl, (b / beta)[:, None]], axis=1), ((0, 1), (0, 0)))
    d = balance(aug)
    aug_b = aug * (1.0 / d)[:, None] * d[None, :]
    cols = jax.vmap(lambda tau: expm(aug_b * tau, max_squarings=ROLLOUT_SQUARINGS)[:nz, nz])(taus)
    return cols * (beta * d[:nz] / d[nz])[None, :]


@jax.custom_jvp
def matvec(Mt, v):
    """``M @ v`` from ``Mt = Mᵀ``, as a sum of the columns of M (the rows of Mt, contiguous):
    elementwise under ``vmap``, so XLA fuses it with the arithmetic around it (a batched
    ``dot`` of tiny matrices is a separate, slower kernel). Its derivative is written with
    ``dot``, whose transpose is a ``dot`` again: the transpose of the column sums would be a
    chain of pads (measured several times slower in the backward pass)."""
    return sum(Mt[j] * v[j] for j in range(Mt.shape[0]))


@matvec.defjvp
def _matvec_jvp(primals, tangents):
    (Mt, v), (dMt, dv) = primals, tangents
    return matvec(Mt, v), jnp.dot(dv, Mt) + jnp.dot(v, dMt)


@jax.custom_jvp
def dot(a, v):
    """``a @ v`` for vectors, written out (see `matvec`); its derivative is a product and a sum
    (the transpose of the written-out sum is one pad per term)."""
    return sum(a[j] * v[j] for j in range(a.shape[0]))


@dot.defjvp
def _dot_jvp(primals, tangents):
    (a, v), (da, dv) = primals, tangents
    return dot(a, v), jnp.sum(da * v) + jnp.sum(a * dv)


@jax.custom_jvp
def _per_member_tangent(x, one):
    """``x`` itself (no work in the forward program); its tangent is multiplied by ``one``, a 1
    for every member of a vmapped batch, so the tangent — and, in reverse mode, the cotangent
    inside a loop — is per member even where ``x`` is shared by the batch. Under vmap of a jvp
    the value comes out batched as well (a custom rule's primal and tangent share their
    batching), so nothing that must stay shared — a branch's predicate — may be derived from it."""
    return x


@_per_member_tangent.defjvp
def _per_member_tangent_jvp(primals, tangents):
    (x, one), (dx, _) = primals, tangents
    return x, dx * one


def _phi_blocks(Lcl, V, h):
    """``(e^{Lh}, Φ₁V, Φ₂V)`` from one exponential, with ``Φ₁V = ∫₀^h e^{L(h−s)} V ds`` and
    ``Φ₂V = ∫₀^h e^{L(h−s)} V (s/h) ds`` (the responses to a constant and to a ramp)."""
    nz, m = Lcl.shape[0], V.shape[1]
    # built by concatenation: scatters into a zero matrix are separate kernels, each compiled
    aug = jnp.block([[Lcl * h, V * h, jnp.zeros((nz, m))],
                     [jnp.zeros((m, nz + m)), jnp.eye(m)],
                     [jnp.zeros((m, nz + 2 * m))]])
    X = expm_balanced(aug, max_squarings=ROLLOUT_SQUARINGS)
    return X[:nz, :nz], X[:nz, nz:nz + m], X[:nz, nz + m:]


def closed_loop_linear(plant: Plant, design: Design, observer: bool, model=None):
    """``(L, b, u_x, u_w)``: the linearised closed loop and the linear control law
    ``u = u_x·x + u_w·w + u_ref`` (full-state feedback when ``observer`` is False);
    ``model`` is ``linearize(plant)`` when the caller has it already."""
    model = linearize(plant) if model is None else model
    A, B = model.A, model.B[:, 0]
    nx = A.shape[0]
    K, obs = design.K, design.observer
    e1 = jnp.zeros(nx).at[0].set(1.0)
    observer = jnp.asarray(observer)
    u_x_obs = -(K[0] + K[1:] @ obs.L) * e1
    if K.shape[0] != nx:   # a controller designed on another model: it sees the plant through y only
        u_x, u_w = u_x_obs, -K[1:]
    else:
        u_x = jnp.where(observer, u_x_obs, -K)
        u_w = jnp.where(observer, -K[1:], jnp.zeros(nx - 1))
    top = jnp.concatenate([A + jnp.outer(B, u_x), jnp.outer(B, u_w)], axis=1)
    bot = jnp.concatenate([jnp.outer(obs.G, e1) + jnp.outer(obs.H, u_x), obs.F + jnp.outer(obs.H, u_w)], axis=1)
    return jnp.concatenate([top, bot], axis=0), jnp.concatenate([B, obs.H]), u_x, u_w


def _checkpoint_block(n_steps: int) -> int:
    """The largest divisor of n_steps not above ~√n_steps (memory ∝ n/b + b for the gradient)."""
    target = max(1, int(n_steps**0.5))
    for b in range(target, 0, -1):
        if n_steps % b == 0:
            return b
    return 1


def pad_shaper(shaper, size: int):
    """The same shaper with zero-amplitude impulses at t = 0 appended up to ``size`` impulses
    (so that shapers of different lengths share one compilation)."""
    extra = size - shaper.amplitudes.shape[0]
    if extra < 0:
        raise ValueError(f"a shaper of {shaper.amplitudes.shape[0]} impulses cannot be padded to {size}")
    return type(shaper)(jnp.concatenate([shaper.amplitudes, jnp.zeros(extra)]),
                        jnp.concatenate([shaper.times, jnp.zeros(extra)]))


def rollout(plant: Plant, design: Design, reference: Reference, options: SimOptions, *,
            t_final: float, dt: float, observer=True, save_every: int = 0):
    """Simulate the hybrid controller (eq. (18)) on the nonlinear plant from rest.

    **Arguments:** the true ``plant``; the ``design`` (gain, observer and the nominal plant of
    the feedforward); the ``reference``; ``options``; static ``t_final`` and ``dt`` (s);
    ``observer`` — reduced-order observer (True) or full-state feedback (False), a bool or a
    traced boolean, so both kinds of feedback share one compilation;
    ``save_every`` — keep every k-th state in a `Trajectory` (0: metrics only).

    The design may come from a different model than ``plant`` (say a two-link design on a
    twenty-link pole): the hybrid controller sees the plant only through the measured cart
    position, so it then always runs with its observer, and ``x_hat`` in the `Trajectory` is
    the design model's estimate.

    **Returns:** ``(Metrics, Trajectory | None)``. Pure: ``jit``, ``vmap`` and ``grad`` apply.
    """
    if design.K.shape[0] != 2 * plant.n_dof and isinstance(observer, bool) and not observer:
        raise ValueError(f"full-state feedback needs a design of the plant's own size: the gain has "
                         f"{design.K.shape[0]} entries, the plant {2 * plant.n_dof} states (use the observer)")
    n_steps = int(round(t_final / dt))
    # Steps run in blocks: the saved samples are taken at block ends, and reverse mode keeps
    # only the carry at each block boundary (jax.checkpoint), recomputing inside a block.
    block = save_every if save_every else _checkpoint_block(n_steps)
    if n_steps % block:
        raise ValueError(f"save_every = {save_every} must divide the {n_steps} steps of the rollout")
    h = float(dt)
    n = plant.n_dof
    nx = 2 * n
    if isinstance(options.noise_std, jax.core.Tracer) or bool(np.any(np.asarray(options.noise_std) != 0)):
        nus = options.noise_std * jax.random.normal(options.noise_key, (n_steps + 1,))
    else:   # no noise, known while tracing: no random numbers to draw (a smaller program)
        nus = jnp.zeros(n_steps + 1)
    # A zero that depends on every input. Starting each carry entry from it makes the carry
    # batched (under vmap) and differentiated (under jvp) from the first iteration, so the
    # fixpoints of scan's and cond's vmap and jvp rules converge on the first pass instead of
    # re-tracing the nested loops once per newly batched entry (halves the trace). The step
    # counter stays unbatched: it keeps the impulse cond a branch.
    is_float = lambda a: jnp.issubdtype(jnp.result_type(a), jnp.floating)
    floats = [a for a in jax.tree.leaves((plant, design, reference, options)) if is_float(a) and jnp.size(a)]
    anchor = nus[0] + sum(jnp.ravel(a)[0] for a in floats)
    zero = 0.0 * jnp.where(jnp.isfinite(anchor), anchor, 0.0)
    # The design, the reference and the options are shared by every member of a vmapped batch,
    # so in the reverse pass the cotangents of the loop's constants derived from them would be
    # summed over the batch at every step — a cross-device all-reduce a step when the batch is
    # sharded. `_per_member_tangent` leaves the values as they are (no work in the forward
    # program) and makes their tangents per member: the loop then accumulates per member and
    # the batch sum happens once, after it.
    one = 1.0 + zero
    # the impulses' steps from the times as given: under vmap of a jvp the spread values are
    # batched too, and the impulse steps must stay shared by the batch (a branch, not a select)
    grid_times = lax.stop_gradient(reference.shaper.times)
    design, reference, options = jax.tree.map(
        lambda a: _per_member_tangent(a, one) if is_float(a) else a,
        (design, reference, options))
    K, obs = design.K, design.observer
    lin = linearize(plant)
    Lcl, b, u_x, u_w = closed_loop_linear(plant, design, observer, lin)
    nz = Lcl.shape[0]
    consts = dynamics_constants(plant)
    A_acc, B_acc = lin.A[n:], lin.B[n:, 0]
    # the unrolled scalar form is fastest for short poles, but its program grows as N² (and
    # its gradient faster): beyond SCALAR_DYNAMICS_MAX_LINKS the matrix form keeps compiles short
    scalar_dynamics = plant.n_links <= SCALAR_DYNAMICS_MAX_LINKS
    # the measurement noise ν enters linearly: y = x₀ + ν, so u moves by u_x[0]·ν
    b_nu = b * u_x[0] + jnp.concatenate([jnp.zeros(nx), obs.G])
    # the remainder lives in the accelerations and, through δu = u − u_lin, along H
    h_ext = jnp.concatenate([jnp.zeros(nx), obs.H])
    V = jnp.concatenate([jnp.eye(nz)[:, n:nx], h_ext[:, None], b[:, None], b_nu[:, None]], axis=1)
    E, Phi1, Phi2 = _phi_blocks(Lcl, V, h)
    # transposed for `matvec`
    Et, P12t, P2t = E.T, (Phi1[:, :n + 1] + Phi2[:, :n + 1]).T, Phi2[:, :n + 1].T
    A_acc_t = A_acc.T
    g_full, g_nu = Phi1[:, n + 1], Phi1[:, n + 2]

    # the shaped step through the gain: impulses i with jump ΔU_i at t_i = k_i h + σ_i, σ ∈ [0, h),
    # sorted by time (for the input just after each, a cumulative sum)
    order = jnp.argsort(grid_times)
    A_i, t_i = reference.shaper.amplitudes[order], reference.shaper.times[order]
    is_step = reference.kind == STEP
    dU = K[0] * reference.move * A_i if is_step else jnp.zeros_like(A_i)
    k_i = jnp.floor(grid_times[order] / h + 1e-9)
    sigma = t_i - k_i * h
    # step k integrates u_s(k) = Σ_{k_i < k} ΔU_i exactly and adds each impulse of the step
    # as ΔU_i ∫_{σ_i}^{h} e^{L(h−s)} b ds (σ = 0 gives g_full: on-grid impulses need no case).
    # Only a handful of steps hold an impulse: their kicks reach the steps as per-step inputs
    # scattered once a block (`run_block`), and the kinked peak search sits in a lax.cond, which
    # stays a branch under vmap when the batch shares its shaper
    c_imp = dU[:, None] * _gamma_b(Lcl, b, h - sigma)
    u_after = jnp.cumsum(dU)                              # u_s just after each impulse

    def u_reference(k, us):
        if is_step:
            return us
        r, dr, ddr = command(reference, k * h)
        nd = design.plant.n_dof      # the feedforward inverts the design model
        q_n = jnp.zeros(nd).at[0].set(r)
        dq_n = jnp.zeros(nd).at[0].set(dr)
        ddq_n = jnp.zeros(nd).at[0].set(ddr)
        u_ff = inverse_dynamics(design.plant, q_n, dq_n, ddq_n)[0]
        return options.feedforward * u_ff + K[0] * r + K[nd] * dr

    mismatched = K.shape[0] != nx

    def estimate(z, nu):
        x, w = z[:nx], z[nx:]
        y = x[0] + nu
        from_observer = jnp.concatenate([y[None], obs.L * y + w])
        x_hat = from_observer if mismatched else jnp.where(observer, from_observer, x.at[0].set(y))
        return y, x_hat

    # the feedback fb = u_x·x + u_w·w is linear in the state: its rate is u_x·ẋ + u_w·ẇ
    w_rate = (obs.F.T @ u_w, u_w @ obs.G, u_w @ obs.H)

    def evaluate(z, k, us, nu):
        """At t_k, with ``us`` the piecewise-constant input then: the accelerations, the input u,
        the remainder ``(ddq − A x − B u_lin, δu)`` of the nonlinear closed loop over its linear
        part (``δu = u − u_lin``) and the rate of the feedback."""
        x, w = z[:nx], z[nx:]
        y, x_hat = estimate(z, nu)
        fb = -dot(K, x_hat)
        u_lin = us + fb
        u = u_reference(k, us) + fb
        u = jnp.where(options.saturation > 0, jnp.clip(u, -options.saturation, options.saturation), u)
        if scalar_dynamics:
            ddq = forward_dynamics_scalar(consts, x[:n], x[n:], u)
        else:
            ddq = forward_dynamics(plant, x[:n], x[n:], u)
        rem = jnp.concatenate([ddq - matvec(A_acc_t, x) - B_acc * u_lin, (u - u_lin)[None]])
        fb_rate = dot(u_x[:n], x[n:]) + dot(u_x[n:], ddq) + dot(w_rate[0], w) + w_rate[1] * y + w_rate[2] * u
        return ddq, u, rem, fb_rate

    def jerk(x, ddq, fb_rate, rem, rem_before):
        """d³q/dt³ from the linear part and the remainder's backward difference."""
        return matvec(A_acc_t, jnp.concatenate([x[n:], ddq])) + B_acc * fb_rate + (rem[:n] - rem_before[:n]) / h

    bound = options.bound
    t_end = n_steps * h
    settle_x_tol, settle_th_tol = options.settle_x_tol, options.settle_theta_tol
    target = reference.move

    def violation(z):
        ex = jnp.abs(z[0] - target) - settle_x_tol
        eth = jnp.abs(z[1]) - settle_th_tol
        return ex, eth

    rate, width = options.soft_rate, options.soft_width
    growth = jnp.exp(rate * h)

    def smoothstep(e, tol):
        """0 below (1 − w)·tol, 1 above (1 + w)·tol, C¹ cubic between (compact support, so
        the inside of the band contributes exactly nothing)."""
        s = jnp.clip((e / tol - (1.0 - width)) / (2.0 * width), 0.0, 1.0)
        return s * s * (3.0 - 2.0 * s)

    def outside(z):
        """Smooth indicator (0…1) of being outside the settling bands (probabilistic OR)."""
        sx = smoothstep(jnp.abs(z[0] - target), settle_x_tol)
        sth = smoothstep(jnp.abs(z[1]), settle_th_tol)
        return sx + sth - sx * sth

    def step(carry, xs):
        z, ddq, dddq, u1, fbr, us, rem, rem_prev, weight, mets, k = carry
        (nu, nu_next), kick, dus = xs
        q_max, dq_max, u_max, t_set, res, div, t_div, soft = mets
        here = k_i == k
        impulse_step = jnp.any(here)
        us_next = us + dus
        # exponential Adams–Bashforth 2: the linear part and u_s exactly, the remainder linear in t
        z_new = (matvec(Et, z) + g_full * us + g_nu * nu + kick
                 + matvec(P12t, rem) - matvec(P2t, rem_prev))
        bad = ~jnp.all(jnp.isfinite(z_new)) | jnp.any(jnp.abs(z_new[:nx]) > bound)
        newly = bad & ~div
        div_n = div | bad
        t_next = (k + 1) * h
        t_div = jnp.where(newly, t_next, t_div)
        z_new = jnp.where(div_n, z, z_new)
        ddq_n, u_n, rem_n, fbr_n = evaluate(z_new, k + 1, us_next, nu_next)
        dddq_n = jerk(z_new[:nx], ddq_n, fbr_n, rem_n, rem)
        # trapezoidal corrector with the remainder at the predicted state (PEC: no second
        # evaluation): the remainder's ramp over the step becomes (rem_n − rem)/h
        z_new = jnp.where(div_n, z, z_new + matvec(P2t, rem_n - 2.0 * rem + rem_prev))

        ok = ~div_n
        # continuous-time peaks on [t_k, t_{k+1}] from Hermite interpolants (see _metrics)

        def kinked():
            """Impulses inside the step kink the velocities: jump of q̈ ≈ ΔU M_L⁻¹e1 (one kink
            per step is resolved exactly; several in one step are lumped at their weighted time),
            and u peaks just after them (the feedback's cubic, kinked there too)."""
            in_step = here * dU         # an impulse at t_k itself is a kink at s = 0
            jump_u = jnp.sum(in_step)
            s_kink = jnp.where(jump_u == 0, 0.5, jnp.sum(in_step * sigma) / jnp.where(jump_u == 0, 1.0, jump_u) / h)
            s_kink = jnp.clip(s_kink, 0.0, 1.0)
            qp = hermite_absmax(z[:n], z_new[:n], z[n:nx], z_new[n:nx], h)    # q̈ jumps: no quintic
            dqp = kinked_hermite_absmax(z[n:nx], z_new[n:nx], ddq, ddq_n, h, jump_u * b[n:nx], s_kink)
            _, xh0 = estimate(z, nu)
            _, xh1 = estimate(z_new, nu)
            fb0, fb1 = -dot(K, xh0), -dot(K, xh1)
            # the feedback's rate jumps with the input: by (u_x·b_x + u_w·b_w)·ΔU
            fb_jump = (dot(u_x, b[:nx]) + dot(u_w, b[nx:])) * jump_u
            u_imp = u_after + kinked_hermite_at(fb0, fb1, fbr, fbr_n, h, fb_jump, s_kink, sigma / h)
            u_imp = jnp.where(options.saturation > 0, jnp.clip(u_imp, -options.saturation, options.saturation), u_imp)
            return qp, dqp, jnp.max(jnp.where(here, jnp.abs(u_imp), 0.0))

        def smooth():
            """No impulse: the peaks of q and q̇ from quintic Hermites (up to the accelerations,
            resp. jerks, at both ends) through the midpoint and a cubic on each half, and u's
            from the cubic of the feedback."""
            qp = quintic_absmax(z[:n], z_new[:n], z[n:nx], z_new[n:nx], ddq, ddq_n, h)
            dqp = quintic_absmax(z[n:nx], z_new[n:nx], ddq, ddq_n, dddq, dddq_n, h)
            if not is_step:
                return qp, dqp, jnp.zeros(())
            up = hermite_absmax(u1, u_n, fbr, fbr_n, h)
            return qp, dqp, jnp.where(options.saturation > 0, jnp.minimum(up, options.saturation), up)

        qp, dqp, u_imp_max = lax.cond(impulse_step, kinked, smooth)
        u_peak = jnp.maximum(jnp.maximum(jnp.abs(u1), jnp.abs(u_n)), u_imp_max)
        q_max = jnp.where(ok, jnp.maximum(q_max, qp), q_max)
        dq_max = jnp.where(ok, jnp.maximum(dq_max, dqp), dq_max)
        u_max = jnp.where(ok, jnp.maximum(u_max, u_peak), u_max)
        # settling: last time either band is left (linear interpolation of the exit)
        ex0, eth0 = violation(z)
        ex1, eth1 = violation(z_new)
        viol1 = (ex1 > 0) | (eth1 > 0)
        fx = jnp.where((ex0 > 0) & (ex1 <= 0), ex0 / jnp.where(ex0 - ex1 == 0, 1.0, ex0 - ex1), 0.0)
        fth = jnp.where((eth0 > 0) & (eth1 <= 0), eth0 / jnp.where(eth0 - eth1 == 0, 1.0, eth0 - eth1), 0.0)
        exit_t = k * h + h * jnp.maximum(fx, fth)
        t_set = jnp.where(viol1, t_next, jnp.where((ex0 > 0) | (eth0 > 0), jnp.maximum(t_set, exit_t), t_set))
        res = jnp.where(ok & (t_next >= options.residual_start),
                        jnp.maximum(res, jnp.abs(z_new[1:n])), res)
        # smooth settling time: ∫ β e^{β(t−T)} s(t) dt (trapezoid), see Metrics.t_settle_soft;
        # the weight e^{β(t_k−T)} is carried and grown by e^{βh} (no exponential per step)
        weight_n = weight * growth
        s0, s1 = outside(z), jnp.where(div_n, 1.0, outside(z_new))
        soft = soft + 0.5 * h * rate * (weight * s0 + weight_n * s1)
        mets = (q_max, dq_max, u_max, t_set, res, div_n, t_div, soft)
        carry = (z_new, ddq_n, dddq_n, u_n, fbr_n, us_next, rem_n, rem, weight_n, mets, k + 1)
        return carry, None

    @jax.checkpoint
    def run_block(carry, nus):
        # The impulses' kicks and input jumps of this block's steps, scattered into per-step
        # inputs of the inner loop: in reverse mode their cotangent is gathered once a block,
        # where a loop constant read at every step would accumulate all the impulses'
        # cotangents at every step. Scattered inside the checkpoint, so the backward pass
        # recomputes them instead of keeping a kick per step of the whole rollout.
        rel = k_i - carry[-1]
        inside = (rel >= 0) & (rel < block)
        at = jnp.clip(rel, 0, block - 1).astype(jnp.int32)
        kicks = jnp.zeros((block, nz)).at[at].add(jnp.where(inside[:, None], c_imp, 0.0))
        dus = jnp.zeros(block).at[at].add(jnp.where(inside, dU, 0.0))
        # each step checkpointed too: the backward pass of a block keeps only the carries and
        # recomputes a step's intermediates where it needs them (measured 15–25 % faster than
        # storing them, and less memory)
        return lax.scan(jax.checkpoint(step), carry, (nus, kicks, dus))[0]

    def block_fn(carry, nus):
        carry = run_block(carry, nus)
        z, u, k = carry[0], carry[3], carry[-1]
        r = command(reference, k * h)[0]
        return carry, (k * h, z, u, r)

    x0 = jnp.zeros(nx).at[1:n].set(options.initial_angles)
    z0 = jnp.concatenate([x0, jnp.zeros(K.shape[0] - 1)]) + zero
    pairs = jnp.stack([nus[:-1], nus[1:]], axis=1).reshape(n_steps // block, block, 2)
    ddq0, u0, rem0, fbr0 = evaluate(z0, 0, zero, nus[0])
    dddq0 = jerk(z0[:nx], ddq0, fbr0, rem0, rem0)
    mets0 = (jnp.abs(z0[:n]), jnp.zeros(n) + zero, jnp.abs(u0), zero, jnp.zeros(n - 1) + zero,
             zero != 0, jnp.inf + zero, zero)
    carry0 = (z0, ddq0, dddq0, u0, fbr0, zero, rem0, rem0, jnp.exp(-rate * t_end) + zero, mets0, jnp.asarray(0))
    carry, saved = lax.scan(block_fn, carry0, pairs)
    z_end = carry[0]
    q_max, dq_max, u_max, t_set, res, div, t_div, soft = carry[9]
    ex, eth = violation(z_end)
    settled = (ex <= 0) & (eth <= 0) & ~div
    t_soft = t_end + jnp.log(soft + jnp.exp(-rate * t_end)) / rate
    metrics = Metrics(q_max, dq_max, u_max, t_set, settled, res, div, t_div, t_soft)
    if not save_every:
        return metrics, None
    ts, zs, us, rs = saved
    x_hat = jax.vmap(lambda z: estimate(z, 0.0)[1])(zs)
    traj = Trajectory(jnp.concatenate([jnp.zeros(1), ts]), jnp.concatenate([z0[None, :n], zs[:, :n]]),
                      jnp.concatenate([z0[None, n:nx], zs[:, n:nx]]), jnp.concatenate([u0[None], us]),
                      jnp.concatenate([estimate(z0, 0.0)[1][None], x_hat]),
                      jnp.concatenate([command(reference, 0.0)[0][None], rs]))
    return metrics, traj


rollout_jit = jax.jit(rollout, static_argnames=("t_final", "dt", "save_every"))
"""`rollout` under ``jit`` (``t_final``, ``dt`` and ``save_every`` static; ``observer`` traced)."""
