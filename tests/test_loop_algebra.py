"""The loop algebra written once (`jflex.numerics._loop_algebra`): the held exponential against the
closed forms of the φ functions, its NumPy twin against it, and the sampled loop against the
loop written out by hand for a scalar plant."""

import jax.numpy as jnp
import numpy as np
import pytest

from jflex.numerics._loop_algebra import (HeldObserver, HeldPlant, held_exponential, held_exponential_np, held_plant,
                                 sampled_loop)


@pytest.mark.parametrize("a", [-3.0, 0.7])
def test_the_held_exponential_is_the_phi_functions(a):
    h, v = 0.3, 2.0
    z = a * h
    phi = [(np.exp(z) - 1) / z, (np.exp(z) - 1 - z) / z**2, (np.exp(z) - 1 - z - z**2 / 2) / z**3]
    E, *P = held_exponential(jnp.array([[a]]), jnp.array([[v]]), h, order=3)
    assert float(E[0, 0]) == pytest.approx(np.exp(z), rel=1e-13)
    for got, want in zip(P, phi):
        assert float(got[0, 0]) == pytest.approx(h * want * v, rel=1e-12)


def test_the_numpy_twin_equals_the_traced_one():
    rng = np.random.default_rng(0)
    A, V = rng.standard_normal((4, 4)), rng.standard_normal((4, 2))
    E, G = held_exponential(jnp.asarray(A), jnp.asarray(V), 0.05)
    E_np, G_np = held_exponential_np(A, V, 0.05)
    np.testing.assert_allclose(E_np, E, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(G_np, G, rtol=1e-12, atol=1e-15)


def test_the_delay_splits_the_held_force():
    """Γ₀ + Γ₁ is the force held over the whole period, whatever the delay."""
    A, B = np.array([[0.0, 1.0], [-4.0, -0.2]]), np.array([0.0, 1.0])
    hp = held_plant(A, B, 0.01, 0.004)
    E, G = held_exponential_np(A, B, 0.01)
    np.testing.assert_allclose(hp.Phi, E, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(hp.G0) + np.asarray(hp.G1), G[:, 0], rtol=1e-12)


def test_the_sampled_loop_of_a_two_state_plant_written_out():
    """x⁺ = Φx + Γ₀u + Γ₁u₋, w⁺ = p w + g y + h u + h₁ u₋, u = −k₀y − k₁(l y + w) − k_u u₋."""
    Phi, G0, G1 = np.array([[1.0, 0.1], [-0.2, 0.9]]), np.array([0.01, 0.1]), np.array([0.002, 0.03])
    p, g, h, h1, l = 0.5, 0.3, 0.07, 0.01, 2.0
    k0, k1, ku = 4.0, 1.5, 0.2
    M = sampled_loop(HeldPlant(Phi, G0, G1), HeldObserver(np.array([[p]]), np.array([g]), np.array([h]),
                                                          np.array([h1]), np.array([l])),
                     np.array([k0, k1]), ku, True)
    ux, uw = np.array([-(k0 + k1 * l), 0.0]), -k1
    want = np.zeros((4, 4))
    want[:2, :2] = Phi + np.outer(G0, ux)
    want[:2, 2], want[:2, 3] = G0 * uw, G1 - G0 * ku
    want[2, :2] = g * np.array([1.0, 0.0]) + h * ux
    want[2, 2], want[2, 3] = p + h * uw, h1 - h * ku
    want[3] = [ux[0], ux[1], uw, -ku]
    np.testing.assert_allclose(M, want, rtol=1e-15)
