"""The start of a fit to records of the cart's position alone: the stiffnesses above the first,
found by a scan of the whole records' output error.

With x the only output, the modes above the first barely move the cart, and their stiffness
a few per cent off makes them slip by cycles over a record: the output error has a local
minimum every 10 to 25 N·m/rad of k2 (on a 20 s record of the independent rig), and a fit from
the paper's start ends in one of them. So such a fit is staged (`staged_start`):

1. every other fitted value, with those stiffnesses and their joints' dampers held at their
   given starts (the first mode, the friction: what the cart's motion shows);
2. each held stiffness and, where fitted, its damper on a grid (`_grid`), each point scored by
   the output error of every whole record run from its fitted initial state under its force;
   stage 1 again at the best point, until the scan keeps what stage 1 held (`ROUNDS`);
3. the scan's best local minima (`CANDIDATES`), each refined with every value free to its
   minimum (at most `REFINE` iterations): the lowest is the start of the fit of all the values
   over the whole records at once (`tuning._output_error.identify`, no continuation).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

import jflex

from ._fit_keys import plant_at
from ._output_error import (Problem, _traced_keys, chain, identify, levenberg_marquardt, log_bounds,
                            residual_sigma)

SPAN = 2.0       # a held stiffness is scanned over start / SPAN … start · SPAN (within its bounds)
POINTS = 601     # log-spaced stiffnesses in that span (the start one of them)
DAMPING = (0.04e-4, 0.1e-4, 0.2e-4, 0.4e-4, 1e-4)   # s: a fitted damper, these times the stiffness
CHUNK = 100      # grid points a compiled call runs (the memory of CHUNK whole-record rollouts)


def held_modes(prob: Problem) -> list[tuple[int, int | None]]:
    """The (stiffness, damper or None) indices into ``prob.fits`` of each fitted stiffness above
    the first joint's, where x is the only output recorded (else none)."""
    if list(prob.segments.outputs) != ["x"]:
        return []
    where = {(f.field, f.index): j for j, f in enumerate(prob.fits)}
    return [(j, where.get(("joint_damping", f.index))) for j, f in enumerate(prob.fits)
            if f.field == "joint_stiffness" and f.index is not None and f.index >= 1]


def _sub_problem(prob: Problem, theta, keep: np.ndarray) -> Problem:
    """``prob`` fitting only the values ``keep`` (P,) bool, the others set into its plant at ``theta``."""
    fits = list(prob.fits)
    held = [f for f, k in zip(fits, keep) if not k]
    plant = plant_at(prob.plant, held, jnp.exp(jnp.asarray(theta)[~keep]))
    bounds = None if prob.bounds is None else prob.bounds[keep]
    return prob._replace(plant=plant, fits=tuple(f for f, k in zip(fits, keep) if k), bounds=bounds)


@functools.partial(jax.jit, static_argnames=("fits", "period", "substeps", "shift"))
def _record_error(plant, thetas, x0, u, y, mask, *, fits, period, substeps, shift: bool):
    """Σ mask·(y − x̂)² of one whole record for each row of ``thetas`` (G, P); with ``shift``,
    the cart's start shifted by its best δ, Σ mask·(y − x̂ − δ)²: the plant is the same anywhere
    on its track, so a shift of the start shifts the whole x̂ (a start taken from a noisy first
    sample, where no stage has fitted it, would otherwise be explained by the modes)."""

    def one(theta):
        xs = jflex.forced_rollout(plant_at(plant, list(fits), jnp.exp(theta)), u, period, x0=x0, substeps=substeps)
        r = mask * (y - xs[:-1, 0])
        return jnp.sum(r**2) - (jnp.sum(r) ** 2 / jnp.sum(mask) if shift else 0.0)

    return jax.vmap(one)(thetas)


def _records(prob: Problem):
    """Each record whole: (first segment, force (K,), x (K,), mask (K,))."""
    seg = prob.segments
    for r in np.unique(seg.record):
        idx = np.nonzero(seg.record == r)[0]
        yield idx[0], seg.u[idx].reshape(-1), seg.y[idx, :, 0].reshape(-1), seg.mask[idx, :, 0].reshape(-1)


def output_error(prob: Problem, thetas, X, shift: bool = False) -> np.ndarray:
    """(G,) the output error of every record, each from its state in ``X`` (S, 2n) (with
    ``shift``, its cart position shifted to its best), at each row of ``thetas`` (G, P) (log
    values)."""
    thetas = np.asarray(thetas, dtype=float)
    pad = -thetas.shape[0] % CHUNK
    rows = np.concatenate([thetas, np.repeat(thetas[-1:], pad, axis=0)])
    total = np.zeros(rows.shape[0])
    for first, u, y, mask in _records(prob):
        for i in range(0, rows.shape[0], CHUNK):
            total[i:i + CHUNK] += np.asarray(_record_error(
                prob.plant, jnp.asarray(rows[i:i + CHUNK]), jnp.asarray(X[first]), jnp.asarray(u), jnp.asarray(y),
                jnp.asarray(mask), fits=_traced_keys(prob.fits), period=prob.period, substeps=prob.substeps,
                shift=shift))
    return total[:thetas.shape[0]]


def _grid(prob: Problem, theta, k: int, c: int | None) -> np.ndarray:
    """(G, P) log values: ``theta`` with stiffness ``k`` (and damper ``c``) on the scan's grid."""
    lo, hi = log_bounds(prob, theta.size)
    ks = np.linspace(max(theta[k] - np.log(SPAN), lo[k]), min(theta[k] + np.log(SPAN), hi[k]), POINTS)
    cs = [None] if c is None else np.log(DAMPING)
    rows = []
    for d in cs:
        g = np.repeat(theta[None, :], POINTS, axis=0)
        g[:, k] = ks
        if d is not None:
            g[:, c] = np.clip(ks + d, lo[c], hi[c])
        rows.append(g)
    return np.concatenate(rows)


def _noise(prob: Problem, theta, X, noise: dict) -> np.ndarray:
    """x's noise level: the given one, else the residuals' at ``(theta, X)``."""
    return np.array([noise.get("x", float(residual_sigma(prob, theta, X, theta.size)[0]))])


ROUNDS = 3       # stage 1 and the scan alternate until the scan keeps what stage 1 held
CANDIDATES = 4   # the scan's best local minima (stiffnesses 2 % apart) that all the values refine
REFINE = 60      # at most this many Levenberg–Marquardt iterations refine each candidate to its minimum


def _candidates(grid: np.ndarray, error: np.ndarray, k: int) -> list[np.ndarray]:
    """The rows of ``grid`` at the `CANDIDATES` lowest local minima of ``error`` along each
    damper's row, their stiffnesses ``k`` at least 2 % apart."""
    rows = error.reshape(-1, POINTS)
    minima = [(rows[r, i], r * POINTS + i) for r in range(rows.shape[0]) for i in range(POINTS)
              if (i == 0 or rows[r, i] <= rows[r, i - 1]) and (i == POINTS - 1 or rows[r, i] <= rows[r, i + 1])]
    kept: list[np.ndarray] = []
    for _, j in sorted(minima):
        if all(abs(grid[j, k] - c[k]) > 0.02 for c in kept):
            kept.append(grid[j])
        if len(kept) == CANDIDATES:
            break
    return kept


def staged_start(prob: Problem, theta0, X0, *, noise: dict, slowest_period: float, callback=None):
    """Stages 1 and 2 of the module's text: the start ``(theta, X)`` from which all the values are
    fitted over the whole records, and the iterations spent. The held values start at the given
    starts (a frequency-domain start cannot place a mode that the cart's motion does not show);
    stage 1 is fitted again at each new choice of the scan (the other values adapt to what is
    held, and the scan then favours it), up to `ROUNDS` times. The scan's minima are close (a
    stiffness 0.03 % off moves the best k2 by tens of per cent), so its `CANDIDATES` best are
    each refined with every value free to its minimum (at most `REFINE` iterations), and the
    lowest kept."""
    modes = held_modes(prob)
    keep = np.ones(len(prob.fits), bool)
    for k, c in modes:
        keep[[k] + ([] if c is None else [c])] = False
    theta = np.where(keep, np.asarray(theta0, dtype=float), np.log([f.start for f in prob.fits]))
    others = keep.any()                    # values to fit in stage 1 (else the scan alone, once)
    X, spent = X0, 0
    if not others:
        X = chain(prob, theta, X0)[0]
        sigma = _noise(prob, theta, X, noise)
    for r in range(ROUNDS if others else 1):
        if others:
            first = identify(_sub_problem(prob, theta, keep), theta[keep], X, noise=noise,
                             slowest_period=slowest_period if r == 0 else 0.0, callback=callback)
            theta[keep], X, sigma, spent = first.theta, first.X, first.sigma, spent + first.iterations
        before = theta.copy()
        for k, c in modes:
            grid = _grid(prob, theta, k, c)
            error = output_error(prob, grid, X, shift=not others)
            theta = grid[int(np.argmin(error))]
        if np.allclose(theta, before, rtol=0, atol=0.5 * np.log(SPAN) / POINTS):
            break
    refined = [levenberg_marquardt(prob, t, X, sigma, max_iter=REFINE, callback=callback)
               for t in _candidates(grid, error, modes[-1][0])]
    best = min(refined, key=lambda s: s.merit)
    return best.theta, best.X, spent + sum(s.iterations for s in refined)
