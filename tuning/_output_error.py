"""Output-error identification of plant values by condensed multiple shooting and Levenberg–Marquardt.

The model is `jflex.forced_rollout`: the plant driven by the recorded force, held over each
sample. Each record is cut into segments (`tuning._segments`) that start from states of their
own, first taken from the data; the unknowns of a step are the fitted values ``θ`` (in their
logarithms, so they stay positive) and each record's initial state (its cart position alone
when it starts from rest), and every later segment's state follows from them by the chain rule
through the segments before it, with the present defects closed (`condensed`): the linearised
continuity holds exactly at every step. A step is judged on the trajectory it stands for, each
record run through its segments from its stepped initial state (`chain`), so the iterates are
one trajectory and the merit is their output error alone. The Jacobian of every segment's
outputs and end state in ``(θ, x₀)`` comes from forward-mode differentiation through the
rollout (``jax.jacfwd``, vmapped over the segments). Each output is weighted by its noise
level, estimated from the residuals (or given) and re-estimated until it settles; the
covariance of ``θ`` is the inverse Gauss–Newton matrix of the condensed problem.

Because the steps are those of one trajectory, the fit converges from where a single-shooting
fit would: the modes must not slip by cycles over the data it sees. `tuning._frequency_start`
moves the stiffnesses onto the records' resonances first (`tuning._cart_only` scans them where
the cart's position is the only output), and the fit runs over growing horizons (`continued`):
one period of the slowest mode (four with one output), doubled until the whole record.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import jflex

from ._fit_keys import plant_at
from ._segments import Segments, subset, truncated


class Problem(NamedTuple):
    """What the fit holds fixed: the nominal ``plant``, the ``fits``, the ``segments``, the
    ``period`` (s) and ``substeps`` of the model, ``rest`` (S, 2n) the state a record starts
    from and ``estimate_initial`` (else the first segment of each record starts at rest, at a
    cart position that is fitted: the plant is the same anywhere on its track); ``bounds`` (P, 2)
    the log values' bounds (None: none)."""

    plant: jflex.Plant
    fits: tuple
    segments: Segments
    period: float
    substeps: int
    rest: np.ndarray
    estimate_initial: bool
    bounds: np.ndarray | None = None


class Fit(NamedTuple):
    """The result: ``theta`` (P,) log values, ``X`` (S, 2n) segment states, ``cov`` (P, P) of
    ``theta``, ``sigma`` (ny,) noise levels, ``cost`` (½ Σ whitened residual²), ``iterations``,
    ``converged`` (`at_minimum`), ``defect`` (the largest continuity violation, relative), the
    final `Gap` and ``information`` (P,) the diagonal of the Gauss–Newton matrix in ``θ``: the
    squared whitened change of the outputs per unit change of a log value, and ``at_bound`` (P,)
    the values that ended on one of their bounds."""

    theta: np.ndarray
    X: np.ndarray
    cov: np.ndarray
    sigma: np.ndarray
    cost: float
    iterations: int
    converged: bool
    defect: float
    gap: Gap
    information: np.ndarray
    at_bound: np.ndarray


@functools.partial(jax.jit, static_argnames=("fits", "period", "substeps", "jacobian"))
def _segments_eval(plant, theta, X, u, state_index, *, fits, period, substeps, jacobian: bool):
    """Outputs (S, L, ny) and end states (S, 2n) of every segment, and with ``jacobian`` their
    forward-mode derivatives in ``theta`` and in the segment's own initial state."""

    def one(th, x0, us):
        p = plant_at(plant, list(fits), jnp.exp(th))
        xs = jflex.forced_rollout(p, us, period, x0=x0, substeps=substeps)
        return xs[:-1][:, state_index], xs[-1]

    if not jacobian:
        return jax.vmap(one, in_axes=(None, 0, 0))(theta, X, u)
    jac = jax.jacfwd(one, argnums=(0, 1))
    return jax.vmap(lambda x0, us: (one(theta, x0, us), jac(theta, x0, us)))(X, u)


def _traced_keys(fits) -> tuple:
    """The fitted keys as the compiled program sees them: their fields and indices alone (a new
    start or bound does not compile it again)."""
    return tuple(f._replace(start=0.0, low=0.0, high=float("inf")) for f in fits)


CHUNK = 4   # segments a compiled call evaluates: every horizon and record length shares its program


def evaluate(prob: Problem, theta, X, jacobian: bool = False):
    """`_segments_eval` over every segment, ``CHUNK`` at a time (the last chunk padded), as NumPy
    arrays: one compilation serves problems of any number of segments."""
    seg = prob.segments
    S = seg.u.shape[0]
    pad = -S % CHUNK
    u = np.concatenate([seg.u, np.zeros((pad,) + seg.u.shape[1:])])
    Xp = np.concatenate([np.asarray(X, dtype=float), np.zeros((pad, X.shape[1]))])
    theta, index = jnp.asarray(theta, dtype=float), jnp.asarray(seg.state_index)
    parts = [_segments_eval(prob.plant, theta, Xp[i:i + CHUNK], u[i:i + CHUNK], index, fits=_traced_keys(prob.fits),
                            period=prob.period, substeps=prob.substeps, jacobian=jacobian)
             for i in range(0, S + pad, CHUNK)]
    return jax.tree.map(lambda *a: np.concatenate([np.asarray(v) for v in a])[:S], *parts)


def _constraints(prob: Problem, X, end):
    """Continuity ``end_s − X_next`` and, from rest, ``X_first − rest``: the (segment, next)
    pairs, the fixed first segments, and the stacked defects."""
    seg = prob.segments
    rows = [(s, int(seg.nxt[s])) for s in range(X.shape[0]) if seg.nxt[s] >= 0]
    c = [np.asarray(end[s]) - X[t] for s, t in rows]
    fixed = [] if prob.estimate_initial else [s for s in range(X.shape[0]) if seg.first[s]]
    c += [(X[s] - prob.rest[s])[1:] for s in fixed]      # at rest; the cart's position is free
    return rows, fixed, np.concatenate(c) if c else np.zeros(0)


def _tolerance(prob: Problem, X):
    """The tolerance of each defect: 10⁻⁶ of each state's size over the record. The steps close
    the defects to first order; the merit that accepts a step adds ``½‖c/τ‖²``."""
    rows, fixed, _ = _constraints(prob, X, X)
    scale = 1e-6 * _scale(X)
    return np.concatenate([scale] * len(rows) + [scale[1:]] * len(fixed)) if rows or fixed else np.zeros(0)


class Condensed(NamedTuple):
    """The problem in the unknowns ``z = (θ, each record's initial state when estimated)``: the
    whitened residuals ``e`` and their Jacobian ``J`` with every later segment's state carried
    by the chain rule through the segments before it (``δX_s = M_s δz + m_s``: the linearised
    continuity holds exactly), and ``M``, ``m``. ``cost`` is ½‖e‖² before the step."""

    e: np.ndarray
    J: np.ndarray
    M: np.ndarray
    m: np.ndarray
    cost: float


def condensed(prob: Problem, theta, X, sigma) -> Condensed:
    seg = prob.segments
    (yh, end), (dy, dend) = evaluate(prob, theta, X, jacobian=True)
    S, L, ny = seg.y.shape
    P, nx = theta.size, X.shape[1]
    nz = P + int(np.sum(seg.first)) * (nx if prob.estimate_initial else 1)
    w = seg.mask / sigma[None, None, :]
    e0 = (w * (seg.y - np.asarray(yh))).reshape(S, L * ny)
    Jt = -(w[..., None] * np.asarray(dy[0])).reshape(S, L * ny, P)
    Jx = -(w[..., None] * np.asarray(dy[1])).reshape(S, L * ny, nx)
    M, m = np.zeros((S, nx, nz)), np.zeros((S, nx))
    k0 = 0
    for s in range(S):
        if seg.first[s]:
            if prob.estimate_initial:
                M[s, :, P + k0 * nx:P + (k0 + 1) * nx] = np.eye(nx)
            else:                              # from rest at an unknown position on the track
                M[s, 0, P + k0] = 1.0
                m[s, 1:] = prob.rest[s, 1:] - X[s, 1:]
            k0 += 1
        t = int(seg.nxt[s])
        if t >= 0:
            M[t] = np.asarray(dend[1][s]) @ M[s]
            M[t, :, :P] += np.asarray(dend[0][s])
            m[t] = np.asarray(dend[1][s]) @ m[s] + (np.asarray(end[s]) - X[t])
    J = np.einsum("sij,sjk->sik", Jx, M)
    J[:, :, :P] += Jt
    e = e0 + np.einsum("sij,sj->si", Jx, m)
    return Condensed(e.reshape(-1), J.reshape(S * L * ny, nz), M, m, 0.5 * float(np.sum(e0**2)))


def _free(c: Condensed, fixed) -> np.ndarray:
    """(nz,) bool: the unknowns that move, every one but the values ``fixed`` (P,) bool (None: none)."""
    free = np.ones(c.J.shape[1], bool)
    if fixed is not None:
        free[:fixed.size] = ~fixed
    return free


def _step(c: Condensed, lam, held=None):
    """The damped Gauss–Newton step in ``z`` (Marquardt's scaling by diag JᵀJ), the values
    ``held`` (P,) bool fixed (their entries 0)."""
    free = _free(c, held)
    J = c.J[:, free]
    H, g = J.T @ J, J.T @ c.e
    d = np.sqrt(np.maximum(np.diag(H), 1e-300 + 1e-15 * np.max(np.diag(H))))
    out = np.zeros(c.J.shape[1])
    out[free] = -np.linalg.solve(H / np.outer(d, d) + lam * np.eye(H.shape[0]), g / d) / d
    return out


def _cost(prob, theta, X, sigma, tau):
    """``½‖e‖² + ½‖c/τ‖²`` and the defects ``c`` at ``(theta, X)`` as they are (the start's
    check and the final report; a step is judged by `_chained_cost`)."""
    seg = prob.segments
    yh, end = evaluate(prob, theta, X)
    e = seg.mask / sigma[None, None, :] * (seg.y - np.asarray(yh))
    c = _constraints(prob, X, end)[2]
    return 0.5 * float(np.sum(e**2) + np.sum((c / tau) ** 2)), c


def chain(prob: Problem, theta, X):
    """One trajectory through the segments: each record's first segment from its state in ``X``
    (at rest where the fit holds it there, at its cart position in ``X``), each later one from the
    end of the one before. Returns the states (S, 2n), whose defects are then 0, and the outputs
    (S, L, ny)."""
    seg = prob.segments
    X = np.asarray(X, dtype=float).copy()
    wave = np.nonzero(seg.first)[0]
    if not prob.estimate_initial:
        X[wave, 1:] = prob.rest[wave, 1:]
    out = np.zeros(seg.y.shape)
    while wave.size:
        yh, end = evaluate(prob._replace(segments=subset(seg, wave), rest=prob.rest[wave]), theta, X[wave])
        out[wave] = yh
        nxt = seg.nxt[wave]
        X[nxt[nxt >= 0]] = end[nxt >= 0]
        wave = nxt[nxt >= 0]
    return X, out


def _chained_cost(prob, theta, X, sigma):
    """`chain` from ``(theta, X)``: its states and its merit ½‖e‖² (no defects left)."""
    seg = prob.segments
    Xc, yh = chain(prob, theta, X)
    e = seg.mask / sigma[None, None, :] * (seg.y - yh)
    return Xc, 0.5 * float(np.sum(e**2))


def _scale(X):
    return np.maximum(np.max(np.abs(X), axis=0), 1e-9)


MAX_LOG_STEP = 0.7   # a fitted value moves by at most a factor e^0.7 ≈ 2 per iteration
STEP_IN_STD = 1e-3   # converged: the Gauss–Newton step moves no value by more than this share of its std …
CHI2_GAIN = 1e-2     # … and predicts a decrease of χ² (= 2 cost) below this
FLOOR_STEP_IN_STD = 0.1   # or no step lowers the merit and the step left is below this share


class Gap(NamedTuple):
    """How far the present point is from the minimum of the quadratic model: the undamped
    Gauss–Newton step's largest move of a fitted value in units of its std (``step_std``) and the
    decrease of χ² it predicts (``chi2``)."""

    step_std: float
    chi2: float


def gap(c: Condensed, P: int, held=None) -> Gap:
    """The `Gap` at ``c``, the values ``held`` (P,) bool (on a bound, pushed out) fixed."""
    free = _free(c, held)
    H, g = c.J[:, free].T @ c.J[:, free], c.J[:, free].T @ c.e
    Hinv = np.linalg.pinv(H, rcond=1e-15, hermitian=True)
    d = -Hinv @ g
    k = int(np.sum(free[:P]))
    std = np.sqrt(np.maximum(np.diag(Hinv)[:k], 1e-300))
    return Gap(float(np.max(np.abs(d[:k]) / std)) if k else 0.0, float(max(-g @ d, 0.0)))


def log_bounds(prob: Problem, P: int) -> tuple[np.ndarray, np.ndarray]:
    if prob.bounds is None:
        return np.full(P, -np.inf), np.full(P, np.inf)
    return prob.bounds[:, 0], prob.bounds[:, 1]


def on_bounds(prob: Problem, theta) -> tuple[np.ndarray, np.ndarray]:
    """(P,) bool twice: the values on their lower and on their upper bound."""
    lo, hi = log_bounds(prob, theta.size)
    return theta <= lo + 1e-12, theta >= hi - 1e-12


def held(prob: Problem, theta, c: Condensed) -> np.ndarray:
    """(P,) the values on a bound that the Gauss–Newton step pushes beyond it."""
    at_lo, at_hi = on_bounds(prob, theta)
    H, g = c.J.T @ c.J, c.J.T @ c.e
    d = -(np.linalg.pinv(H, rcond=1e-15, hermitian=True) @ g)[:theta.size]
    return (at_lo & (d < 0)) | (at_hi & (d > 0))


def at_minimum(g: Gap, stalled: bool = False) -> bool:
    """The statistical stopping rule (docs/method.md, "When a fit has converged"): the step left
    is below `STEP_IN_STD` of every value's std and its χ² gain below `CHI2_GAIN`; or, where no
    step lowers the merit any more (the arithmetic's floor), below `FLOOR_STEP_IN_STD`."""
    return (g.step_std < STEP_IN_STD and g.chi2 < CHI2_GAIN) or (stalled and g.step_std < FLOOR_STEP_IN_STD)


class Stop(NamedTuple):
    """`levenberg_marquardt`'s result: the point, its merit, the iterations and whether it
    ``stalled`` (no step lowered the merit)."""

    theta: np.ndarray
    X: np.ndarray
    merit: float
    iterations: int
    stalled: bool = False


def levenberg_marquardt(prob: Problem, theta, X, sigma, *, max_iter: int = 60, tol: float = 0.0,
                        callback=None) -> Stop:
    """Levenberg–Marquardt on the condensed problem from ``(theta, X)`` at fixed noise levels
    ``sigma``, until `at_minimum`, or (``tol`` > 0, a continuation stage) an iteration gains
    less than ``tol`` of the merit, or no step lowers the merit, or ``max_iter``."""
    lam, P = 1e-4, theta.size
    lo, hi = log_bounds(prob, P)
    X, merit = _chained_cost(prob, theta, X, sigma)
    cond = condensed(prob, theta, X, sigma)
    it, stalled = 0, False
    for it in range(1, max_iter + 1):
        fixed = held(prob, theta, cond)
        if at_minimum(gap(cond, P, fixed)):
            it -= 1
            break
        for _ in range(16):
            dz = _step(cond, lam, fixed)
            # each fitted value moves by at most a factor e^0.7 (a value the data barely sees, a
            # friction heading for 0, would otherwise take the whole step's length with it) and
            # stays within its bounds
            dz[:P] = np.clip(theta + np.clip(dz[:P], -MAX_LOG_STEP, MAX_LOG_STEP), lo, hi) - theta
            t1 = theta + dz[:P]
            X1, merit1 = _chained_cost(prob, t1, X + np.einsum("sij,j->si", cond.M, dz), sigma)
            if np.isfinite(merit1) and merit1 <= merit:
                break
            lam *= 10.0
        else:
            stalled = True                     # no step lowers the merit
            break
        done = tol > 0 and merit - merit1 <= tol * merit
        theta, X, merit, lam = t1, X1, merit1, max(lam / 10.0, 1e-12)
        cond = condensed(prob, theta, X, sigma)
        if callback is not None:
            callback(it, merit)
        if done:
            break
    return Stop(theta, X, merit, it, stalled)


def _defect(prob, c, X):
    """The largest defect relative to its state's size."""
    return float(np.max(np.abs(c) / (1e6 * _tolerance(prob, X)))) if c.size else 0.0


def residual_sigma(prob: Problem, theta, X, n_params: int) -> np.ndarray:
    """Each output's noise level from the residuals, ``√(RSS / (N − p·N/N_total))``."""
    seg = prob.segments
    yh, _ = evaluate(prob, theta, X)
    r = seg.mask * (seg.y - np.asarray(yh))
    n = np.sum(seg.mask, axis=(0, 1))
    dof = n - n_params * n / np.sum(n)
    return np.sqrt(np.sum(r**2, axis=(0, 1)) / np.maximum(dof, 1.0))


def covariance(c: Condensed, P: int, fixed=None) -> np.ndarray:
    """The covariance of the ``P`` values ``θ``: their block of ``(JᵀJ)⁻¹`` of the condensed
    problem (the exactly continuous trajectory's Jacobian in ``θ`` and the estimated initial
    states), the residuals whitened by the noise levels; the values ``fixed`` (on a bound) held,
    their rows and columns 0."""
    free = _free(c, fixed)
    out = np.zeros((P, P))
    k = np.nonzero(free[:P])[0]
    inv = np.linalg.pinv(c.J[:, free].T @ c.J[:, free], rcond=1e-15, hermitian=True)
    out[np.ix_(k, k)] = inv[:k.size, :k.size]
    return out


FIRST_PERIODS = {True: 4.0, False: 1.0}   # the first horizon in periods of the slowest mode: one output, more


def horizons(prob: Problem, slowest_period: float) -> list[int]:
    """The continuation's horizons (samples): one period of the slowest mode (four where one
    output is recorded), doubled until the whole record. A fit over a horizon that lets no mode
    slip by a cycle starts the next."""
    longest = int(np.max(prob.segments.start)) + prob.segments.u.shape[1]
    if slowest_period <= 0:
        return [longest]
    out, h = [], FIRST_PERIODS[len(prob.segments.outputs) == 1] * slowest_period / prob.period
    while h < longest:
        out.append(int(h))
        h *= 2.0
    return out + [longest]


def continued(prob: Problem, theta, X, sigma, slowest_period: float, callback=None):
    """LM over growing horizons (`horizons`): each fit on the segments that start within it,
    the later segments keeping their data-based states."""
    its = 0
    for h in horizons(prob, slowest_period)[:-1]:
        seg, keep = truncated(prob.segments, h)
        sub = prob._replace(segments=seg, rest=prob.rest[keep])
        # a stage only starts the next: it stops once an iteration gains less than 0.1 %
        stage = levenberg_marquardt(sub, theta, X[keep], sigma, max_iter=30, tol=1e-3, callback=callback)
        theta, Xk, k = stage.theta, stage.X, stage.iterations
        X = X.copy()
        X[keep] = Xk
        its += k
    return theta, X, its


def identify(prob: Problem, theta0, X0, *, noise: dict, rounds: int = 5, slowest_period: float = 0.0,
             callback=None) -> Fit:
    """Fit from ``(theta0, X0)``; ``noise`` {output: σ} fixes those outputs' levels, the others
    are estimated from the residuals and the fit repeated until they change by < 1 %. Converged
    means `at_minimum` at the final noise levels."""
    seg = prob.segments
    fixed = np.array([noise.get(n, np.nan) for n in seg.outputs])
    rms = np.sqrt(np.sum((seg.mask * seg.y) ** 2, axis=(0, 1)) / np.sum(seg.mask, axis=(0, 1)))
    sigma = np.where(np.isnan(fixed), 1e-3 * np.maximum(rms, 1e-12), fixed)
    start, _ = _cost(prob, np.asarray(theta0, float), np.asarray(X0, float), sigma, _tolerance(prob, X0))
    if not np.isfinite(start):
        raise ValueError(f"the model's response to the records is not finite at the fit's start (the largest "
                         f"|u| is {np.max(np.abs(seg.u)):.3g} N): check the records for values no rig records")
    theta, X, total = continued(prob, np.asarray(theta0, float), np.asarray(X0, float), sigma, slowest_period,
                                callback)
    for r in range(rounds + 1):
        stop = levenberg_marquardt(prob, theta, X, sigma, callback=callback)
        theta, X, total = stop.theta, stop.X, total + stop.iterations
        new = np.where(np.isnan(fixed), residual_sigma(prob, theta, X, theta.size), fixed)
        settled = np.all(np.abs(new / sigma - 1) < 0.01)
        sigma = new
        cond = condensed(prob, theta, X, sigma)
        stopped = held(prob, theta, cond)
        last = gap(cond, theta.size, stopped)
        done = at_minimum(last, stop.stalled)
        if (settled and done) or r == rounds:
            break
    tau = _tolerance(prob, X)
    cost, c = _cost(prob, theta, X, sigma, tau)
    information = np.einsum("ij,ij->j", cond.J[:, :theta.size], cond.J[:, :theta.size])
    on_bound = np.logical_or(*on_bounds(prob, theta))
    return Fit(theta, X, covariance(cond, theta.size, on_bound), sigma, cost, total, done,
               _defect(prob, c, X), last, information, on_bound)
