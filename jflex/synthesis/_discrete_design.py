"""A digital controller designed for its rate (``[controller] design = "discrete"``).

The plant is sampled by a zero-order hold with the computation delay τ (0 ≤ τ ≤ T): over one
period the previous force acts for τ and the new one for T − τ, so

    x⁺ = Φ x + Γ₀ u + Γ₁ u₋,   Φ = e^{AT},  Γ₀ = ∫₀^{T−τ} e^{As} ds B,  Γ₁ = e^{A(T−τ)} ∫₀^τ e^{As} ds B,

and the force still applied, ``u₋``, is a state. The gain is dlqr's on ``(x, u₋)`` with the
continuous weights over one period (``Q T`` on x, none on u₋, ``R T``), so that it tends to the
continuous design as T → 0. The reduced-order observer of the cart position is the same Gopinath
form as the continuous one on the sampled plant, ``w⁺ = F w + G y + H u + H₁ u₋``, with
``x̂ = (y, L y + w)`` and error ``e⁺ = F e``; its poles are the continuous observer's mapped by
``e^{pT}``, and it is fed both forces the plant receives. The control is
``u = u_ref − K x̂ − K_u u₋``. The shapers are designed on the sampled loop's modes
(``s = ln z / T`` of ``Φ − Γ K``).

With integral action the regulator's state is ``(x, u₋, ξ)`` with the sampled integrator
``ξ⁺ = ξ + T x₀`` (the controller sums ``T (y − r)`` at its samples), its weight ``W T``, and
the law gains ``−K_i ξ``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._dlqr import dlqr_gain
from ..plant._linear import linearize
from ..numerics._loop_algebra import HeldObserver, HeldPlant, held_plant, regulated_plant, sampled_loop, with_sampled_integral
from ._observer import Observer, reduced_order_observer
from ._place import check_placement

DESIGNS = ("emulation", "discrete")


class DiscreteLaw(NamedTuple):
    """The controller designed for the rate: ``K`` (nx,) on the estimate, ``Ku`` on the force
    still applied, ``observer`` the sampled reduced-order observer (its ``H`` the new force's
    input) and ``H1`` (nx − 1,) the previous force's; ``plant`` the sampled plant; ``Ki`` the
    gain on the sampled integral ξ (None without integral action)."""

    K: jnp.ndarray
    Ku: jnp.ndarray
    observer: Observer
    H1: jnp.ndarray
    plant: HeldPlant
    Ki: jnp.ndarray | None = None


def law_gains(law: DiscreteLaw) -> np.ndarray:
    """The regulator's gain on ``(x, u₋[, ξ])`` (NumPy, a row)."""
    Ki = [] if law.Ki is None else [float(law.Ki)]
    return np.concatenate([np.asarray(law.K, float), [float(law.Ku)], Ki])[None, :]


def discrete_law(design, period, delay, A=None, B=None) -> DiscreteLaw:
    """The `DiscreteLaw` of ``design``'s weights and observer poles at this rate, on its plant's
    linear model ``(A, B)`` (computed when not given). Traceable."""
    if A is None:
        model = linearize(design.plant)
        A, B = model.A, model.B
    hp = held_plant(A, B, period, delay)
    nx = hp.Phi.shape[0]
    integral = design.Ki is not None
    Phi_a, G_a = regulated_plant(hp, period, integral)
    Q_a = jnp.zeros(Phi_a.shape).at[:nx, :nx].set(design.Q * period)
    if integral:
        Q_a = Q_a.at[nx + 1, nx + 1].set(design.W * period)
    K_a, _ = dlqr_gain(Phi_a, G_a, Q_a, design.R * period)
    z_poles = jnp.exp(jnp.linalg.eigvals(design.observer.F) * period)
    obs = reduced_order_observer(hp.Phi, hp.G0, z_poles)
    H1 = hp.G1[1:] - obs.L * hp.G1[0]
    return DiscreteLaw(K_a[0, :nx], K_a[0, nx], obs, H1, hp, K_a[0, nx + 1] if integral else None)


_discrete_law_jit = jax.jit(discrete_law)


def checked_discrete_law(design, period: float, delay: float, A=None, B=None) -> DiscreteLaw:
    """`discrete_law` compiled, then checked in NumPy: the DARE residual and a stable
    full-state loop (`dare_check`), and the observer's error poles where they were asked
    (`check_placement`); ``ValueError`` in one line naming the period otherwise."""
    if A is None:
        model = linearize(design.plant)
        A, B = model.A, model.B
    T, tau = float(period), float(delay)
    law = _discrete_law_jit(design, T, tau, A, B)
    where = f"controller.design = \"discrete\" at controller.sample_period = {T:g} s"
    hp = HeldPlant(*(np.asarray(v, float) for v in law.plant))
    Phi = hp.Phi
    Phi_a, G_a = regulated_plant(hp, T, law.Ki is not None, np)
    K_a = law_gains(law)
    rho = np.max(np.abs(np.linalg.eigvals(Phi_a - G_a @ K_a)))
    if not (np.all(np.isfinite(K_a)) and rho < 1):
        raise ValueError(f"{where}: the sampled regulator failed its check (closed-loop spectral radius {rho:.6g}, "
                         f"needs < 1)")
    z_poles = np.exp(np.linalg.eigvals(np.asarray(design.observer.F, float)) * T)
    try:
        check_placement(Phi[1:, 1:].T, Phi[0:1, 1:].T, np.asarray(law.observer.L)[None, :], z_poles)
    except ValueError as e:
        raise ValueError(f"{where}: the sampled observer cannot be placed, the sampled plant is (nearly) "
                         f"unobservable there (a mode ω with ωT near a multiple of 2π); choose another period "
                         f"({e})") from None
    return law


def law_closed_loop(law: DiscreteLaw, observer: bool = True, period: float | None = None) -> np.ndarray:
    """The sampled loop from one sample to the next on ``(x, w, u₋)`` (NumPy, `sampled_loop`),
    with integral action on ``(x, w, u₋, ξ)`` (``period`` then needed): its spectral radius
    below 1 is the loop's stability."""
    hp = HeldPlant(*(np.asarray(v, float) for v in law.plant))
    L, F, G, H = (np.asarray(v, float) for v in law.observer)
    M = sampled_loop(hp, HeldObserver(F, G, H, np.asarray(law.H1, float), L), np.asarray(law.K, float),
                     float(law.Ku), observer)
    Ki = None if law.Ki is None else float(law.Ki)
    return with_sampled_integral(M, np.concatenate([hp.G0, H, [1.0]]), Ki, period)


def sampled_modes(law: DiscreteLaw, period: float):
    """``(ω_n, ζ)`` of the oscillatory modes of the sampled full-state loop ``Φ − Γ K`` on
    ``(x, u₋[, ξ])``, as continuous equivalents ``s = ln z / T``, ω_n ascending (NumPy)."""
    hp = HeldPlant(*(np.asarray(v, float) for v in law.plant))
    Phi_a, G_a = regulated_plant(hp, float(period), law.Ki is not None, np)
    z = np.linalg.eigvals(Phi_a - G_a @ law_gains(law))
    z = z[np.abs(z) > 1e-300]
    s = np.log(z.astype(complex)) / float(period)
    osc = s[s.imag > 1e-9 * np.maximum(1.0, np.abs(s))]
    osc = osc[np.argsort(np.abs(osc))]
    wn = np.abs(osc)
    return wn, -osc.real / wn


def shaping_modes(design, sampling=None, model=None):
    """``(ω_n, ζ)`` the case shapers are designed on: the continuous loop's closed-loop modes, or
    for a controller designed for its rate (``sampling.design == "discrete"``) the sampled
    loop's (`sampled_modes`). NumPy, eagerly."""
    if sampling is None or sampling.design != "discrete":
        from ._design import closed_loop_modes

        return closed_loop_modes(design, None, model)
    T = float(sampling.period)
    return sampled_modes(checked_discrete_law(design, T, float(sampling.delay)), T)

