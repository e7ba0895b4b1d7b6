"""``place`` with python-control's signature, shapes and errors, on `jflex.place`."""

from __future__ import annotations

import numpy as np
from control.exception import ControlDimension

from ..synthesis._place import place as _place
from ._checks import matrix, traced


def place(A, B, p):
    """Gain K with the eigenvalues of ``A − BK`` at ``p``, as `control.place`.

    One input: jflex's resolvent placement, differentiable under ``jax.grad`` in A, B and the
    poles. Several inputs: the best-conditioned of SciPy's Tits–Yang and KNV0 placements (the same
    Tits–Yang algorithm as python-control, so never worse conditioned), not differentiable.
    Either way the placed eigenvalues are verified to 1e-6 of the poles' scale, else ValueError;
    python-control's ControlDimension for a non-square A or a B of other rows.
    """
    A, B = matrix(A), matrix(B)
    if A.shape[0] != A.shape[1]:
        raise ControlDimension("A must be a square matrix")
    if B.shape[0] != A.shape[0]:
        raise ControlDimension(f"Incompatible dimensions of B matrix; expected ({A.shape[0]}, m) but found {B.shape}")
    count = int(np.size(p))        # the shape is known under jit too: checked before any traced step
    if count > A.shape[0]:
        raise ValueError(f"maximum number of poles is {A.shape[0]} but you asked for {count}")
    if traced(A, B, p):
        return _place(A, B, p)
    poles = np.atleast_1d(np.squeeze(np.asarray(p)))
    return np.asarray(_place(A, B, poles))
