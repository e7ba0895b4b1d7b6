"""A uniform Euler–Bernoulli beam lumped into N rigid links, and the modes of a plant.

**Lumping rule.** The pole of length L is cut into N equal segments of length ``l = L/N``. Each
segment becomes a rigid link carrying its whole mass ``ρA·l`` as a point mass at its midpoint
(the plant's model; rotary inertia is neglected, as in Euler–Bernoulli theory). Bending energy
is carried by the joint springs: between two neighbouring midpoints (a distance l apart) the
curvature is ``κ ≈ Δθ/l``, so the energy ``½ EI κ² l`` of that stretch of beam is a spring
``k = EI/l`` at the joint between them. The clamp spring represents only the half segment from
the clamp to the first midpoint, ``l/2``, so ``k_1 = EI/(l/2) = 2EI/l``. With these, the
cart-held, gravity-free frequencies converge to the clamped–free beam's
``(β_i L)² √(EI/(ρA L⁴))`` as N grows (measured order in docs/results.md and the tests).

**A compliant base.** ``base_stiffness`` (optional) replaces the clamp spring by a joint of that
stiffness — a pole on a soft mount. The paper's pole is such a pole: ``base_stiffness = 5``,
``EI = 500``, ``rho_A = 0.05``, ``length = 2`` lumped into two links is exactly its model
(masses 0.05 kg, lengths 1 m, springs 5 and 500).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ._linear import linearize
from ._plant import Plant, make_plant

BEAM_KEYS = ("length", "EI", "rho_A", "n_links")
BEAM_OPTIONAL = ("base_stiffness", "damping")
# the most links jflex designs for (2·(N+1) states; see jflex.io._budget.MAX_STATES)
MAX_LINKS = 999
CLAMPED_FREE_BETA_L = (1.875104068711961, 4.694091132974175, 7.854757438237613)


def beam_plant(length, EI, rho_A, n_links, cart_mass=1.0, gravity=9.8, base_stiffness=None, damping=None,
               **friction) -> Plant:
    """The N-link plant of a uniform beam (see the module docstring for the lumping rule);
    ``base_stiffness`` (N·m/rad) replaces the clamp spring ``2EI/l`` by a compliant mount;
    ``damping`` (s) gives each joint a damper of that many seconds times its stiffness
    (stiffness-proportional damping); ``friction`` the cart's (`make_plant`)."""
    for name, v in (("length", length), ("EI", EI), ("rho_A", rho_A)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
            raise ValueError(f"plant.beam.{name} = {v!r} is invalid: it must be a positive number")
    if isinstance(n_links, bool) or not isinstance(n_links, int) or not 1 <= n_links <= MAX_LINKS:
        raise ValueError(f"plant.beam.n_links = {n_links!r} is invalid: it must be an integer in 1 … {MAX_LINKS}")
    l = float(length) / n_links
    k = np.full(n_links, float(EI) / l)
    k[0] = 2.0 * float(EI) / l
    if base_stiffness is not None:
        if isinstance(base_stiffness, bool) or not isinstance(base_stiffness, (int, float)) \
                or not np.isfinite(base_stiffness) or base_stiffness <= 0:
            raise ValueError(f"plant.beam.base_stiffness = {base_stiffness!r} is invalid: it must be a positive number")
        k[0] = float(base_stiffness)
    if damping is not None and (isinstance(damping, bool) or not isinstance(damping, (int, float))
                                or not np.isfinite(damping) or damping < 0):
        raise ValueError(f"plant.beam.damping = {damping!r} is invalid: it must be a number ≥ 0 (s)")
    c = None if damping is None else float(damping) * k
    return make_plant(cart_mass, np.full(n_links, float(rho_A) * l), np.full(n_links, l), k, gravity, c, **friction)


def clamped_free_frequencies(length, EI, rho_A, count: int = 3) -> np.ndarray:
    """The first clamped–free Euler–Bernoulli frequencies (rad/s), up to three."""
    return np.asarray(CLAMPED_FREE_BETA_L[:count]) ** 2 * np.sqrt(EI / (rho_A * length**4))


def natural_modes(plant: Plant, fixed_base: bool = False, gravity: bool = True):
    """Undamped natural modes about the upright rest point.

    Solves ``G_L v = ω² M_L v`` (eq. (6) without damping); with ``fixed_base`` the cart row and
    column are removed (the cart held still). Returns ``(omega_n, zeta, shapes, n_rigid,
    n_unstable)``: frequencies (rad/s, ascending) of the oscillatory modes, their damping ratios
    (zero without damping), mode shapes (columns, in the plant's coordinates, normalised to unit
    max), the number of rigid-body modes (ω = 0) and of unstable ones (negative stiffness, e.g.
    gravity beating the springs). With viscous damping (``N_L ≠ 0``), ``omega_n`` and ``zeta``
    are those of the damped eigenvalues (`damped_modes`), matched to the undamped shapes by order.
    """
    if not gravity:
        plant = plant._replace(gravity=plant.gravity * 0.0)
    model = linearize(plant)
    M, G = np.asarray(model.M_L), np.asarray(model.G_L)
    if fixed_base:
        M, G = M[1:, 1:], G[1:, 1:]
    # the symmetric-definite generalised problem (LAPACK sygvd)
    lam, V = scipy.linalg.eigh(0.5 * (G + G.T), 0.5 * (M + M.T))
    # rigid-body modes are exact zeros, found at round-off of the largest eigenvalue; the
    # lowest bending mode of a fine lumping sits ~10⁹ below the highest, so the cut is tight
    scale = max(1.0, float(np.max(np.abs(lam))))
    rigid = np.abs(lam) <= 1e-12 * scale
    unstable = lam < -1e-12 * scale
    osc = ~rigid & ~unstable
    omega = np.sqrt(lam[osc])
    shapes = V[:, osc]
    shapes = shapes / np.max(np.abs(shapes), axis=0, keepdims=True)
    order = np.argsort(omega)
    omega, zeta = omega[order], np.zeros(int(osc.sum()))
    N = np.asarray(model.N_L)[1:, 1:] if fixed_base else np.asarray(model.N_L)
    if np.any(N != 0):
        wd, zd = damped_modes(M, N, G)
        k = min(wd.size, omega.size)
        omega, zeta = wd[:k], zd[:k]
        order = order[:k]
    return omega, zeta, shapes[:, order], int(rigid.sum()), int(unstable.sum())


def damped_modes(M, N, G):
    """``(ω_n, ζ)`` of the oscillatory eigenvalue pairs of ``M q̈ + N q̇ + G q = 0``, ω_n ascending."""
    n = M.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, G), -np.linalg.solve(M, N)]])
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 1e-9 * np.maximum(1.0, np.abs(lam))]
    wn = np.abs(lam)
    order = np.argsort(wn)
    return wn[order], -lam.real[order] / wn[order]
