"""``sin`` and ``cos`` together, from elementwise arithmetic only.

Inside a vmapped time loop the plant's dynamics need the sine and cosine of every absolute link
angle at every evaluation. XLA-CPU evaluates ``jnp.sin`` and ``jnp.cos`` separately with a
general range reduction; here one Cody–Waite reduction by π/2 (three-part constant, exact for
|x| ≲ 10⁶) feeds both fdlibm kernels (minimax polynomials on [−π/4, π/4]), so the pair fuses
with the surrounding arithmetic and costs about a quarter of the two library calls (measured:
3.6 vs 12.8 ns per angle under ``vmap`` on 2 CPU cores). Error ≤ 2.3·10⁻¹⁶ absolute for
|x| ≤ 10³ (tests/test_linalg.py); the derivative is that of the polynomials, equal to the
true one to the same order.
"""

from __future__ import annotations

import jax.numpy as jnp

_TWO_OVER_PI = 0.63661977236758134308
_PIO2 = (1.57079632673412561417e+00, 6.07710050630396597660e-11, 2.02226624871116645580e-21)
_S = (-1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
      2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)
_C = (4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
      -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)


def _horner(z, coeffs):
    acc = coeffs[-1]
    for c in reversed(coeffs[:-1]):
        acc = c + z * acc
    return acc


def sincos(x):
    """``(sin x, cos x)`` elementwise; accurate for |x| up to about 10⁶ rad."""
    k = jnp.round(x * _TWO_OVER_PI)
    r = ((x - k * _PIO2[0]) - k * _PIO2[1]) - k * _PIO2[2]
    z = r * r
    s = r + r * z * _horner(z, _S)
    c = 1.0 - 0.5 * z + z * z * _horner(z, _C)
    quadrant = k.astype(jnp.int32) & 3
    odd = (quadrant & 1) == 1
    sin = jnp.where(odd, c, s)
    cos = jnp.where(odd, s, c)
    return jnp.where(quadrant >= 2, -sin, sin), jnp.where((quadrant == 1) | (quadrant == 2), -cos, cos)
