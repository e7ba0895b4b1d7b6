"""Arguments as python-control takes them: arrays at least 2-D, shapes and symmetry checked with
python-control's exception classes and messages, its ``method`` values, its call forms."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from control.exception import ControlArgument, ControlDimension, ControlSlycot, slycot_check

from ..synthesis._lqr import LqrError

__all__ = ["LqrError", "traced", "matrix", "check_shape", "check_method", "system_args", "with_integrators"]


def traced(*values) -> bool:
    """Whether any value is a JAX tracer (under ``jit``, ``grad`` or ``vmap``)."""
    return any(isinstance(v, jax.core.Tracer) for v in values)


def matrix(M):
    """``M`` as a 2-D float array: NumPy, or a jax array when it is traced."""
    if M is None:
        return None
    if traced(M):
        return jnp.atleast_2d(jnp.asarray(M, dtype=float))
    try:
        out = np.array(M, ndmin=2, dtype=float)
    except (TypeError, ValueError) as e:
        raise ControlArgument(f"a matrix argument is not numeric: {e}") from None
    return out


def check_shape(M, n: int, m: int, square: bool = False, symmetric: bool = False, name: str = "??"):
    """python-control's ``_check_shape``: ControlDimension for a wrong shape, ControlArgument for
    an asymmetric matrix (|M − Mᵀ| above 100 ε of its size), and ControlArgument for NaN or inf."""
    if M.ndim != 2 or ((square or symmetric) and M.shape[0] != M.shape[1]):
        raise ControlDimension(f"{name} must be a square matrix")
    if M.shape[0] != n or M.shape[1] != m:
        raise ControlDimension(f"Incompatible dimensions of {name} matrix; expected ({n}, {m}) but found {M.shape}")
    if not traced(M):
        if not np.all(np.isfinite(M)):
            raise ControlArgument(f"{name} contains NaN or inf")
        if symmetric and np.abs(M - M.T).max(initial=0.0) > 100 * np.finfo(float).eps * max(np.abs(M).max(initial=0.0), 1.0):
            raise ControlArgument(f"{name} must be a symmetric matrix")
    return M


def check_method(method, stabilizing: bool = True) -> None:
    """python-control's methods: None, 'scipy' or 'slycot' (which needs slycot installed). The
    solution is jflex's either way; ``stabilizing=False`` is refused as python-control refuses it
    without slycot."""
    if method not in (None, "scipy", "slycot"):
        raise ControlArgument(f"Unknown method {method}")
    if method == "slycot" and not slycot_check():
        raise ControlSlycot("Can't find slycot module (method='slycot'; jflex's own solver is used with "
                            "method=None or 'scipy')")
    if not stabilizing:
        raise ControlArgument("method='scipy' not valid when stabilizing is not True (jflex computes the "
                              "stabilising solution only)")


def system_args(args, discrete: bool):
    """``(A, B, Q, R, N)`` of the call forms ``(A, B, Q, R[, N])`` and ``(sys, Q, R[, N])``."""
    from control import LTI, StateSpace, isctime

    name = "dlqr" if discrete else "lqr"
    if len(args) < 3:
        raise ControlArgument("not enough input arguments")
    if discrete and isinstance(args[0], LTI) and isctime(args[0], strict=True):
        raise ControlArgument("dsys must be discrete time (dt != 0)")
    if isinstance(args[0], StateSpace):
        A, B, rest = args[0].A, args[0].B, args[1:]
    elif isinstance(args[0], LTI):
        raise ControlArgument("LTI system must be in state space form")
    else:
        A, B, rest = args[0], args[1], args[2:]
    if len(rest) < 2:
        raise ControlArgument("not enough input arguments")
    if len(rest) > 3:
        raise ControlArgument(f"{name}: too many input arguments ({len(args)})")
    Q, R = matrix(rest[0]), matrix(rest[1])
    N = matrix(rest[2]) if len(rest) == 3 else None
    return matrix(A), matrix(B), Q, R, N


def with_integrators(A, B, integral_action, discrete: bool):
    """The plant augmented with integrators of ``integral_action @ x`` (python-control's form:
    ``ż = Cx`` continuous, ``z⁺ = z + Cx`` discrete)."""
    if integral_action is None:
        return A, B
    if not isinstance(integral_action, np.ndarray):
        raise ControlArgument("Integral action must pass an array")
    n, m = A.shape[0], B.shape[1]
    if integral_action.ndim != 2 or integral_action.shape[1] != n:
        raise ControlArgument("Integral gain size must match system state size")
    C = np.asarray(integral_action, dtype=float)
    k = C.shape[0]
    xp = jnp if traced(A, B) else np
    A = xp.block([[A, xp.zeros((n, k))], [C, xp.eye(k) if discrete else xp.zeros((k, k))]])
    B = xp.vstack([B, xp.zeros((k, m))])
    return A, B
