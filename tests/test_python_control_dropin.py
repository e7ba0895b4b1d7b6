"""jflex.python_control as a drop-in for python-control: its exception classes on bad arguments,
its (and SciPy's) answers on arrays, and gradients checked against finite differences."""

import warnings

import control
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from control.exception import ControlArgument, ControlDimension

import jflex
import jflex.python_control as jpc

jax.config.update("jax_enable_x64", True)

# the references must be python-control's own functions, not the drop-ins substituted for them
assert control.lqr is not jpc.lqr and control.place is not jpc.place and control.care is not jpc.care

A = np.array([[0.0, 1.0], [-2.0, -3.0]])
B = np.array([[0.0], [1.0]])
AD = np.array([[1.0, 0.1], [0.0, 1.0]])
BD = np.array([[0.005], [0.1]])
I1, I2 = np.eye(1), np.eye(2)
NONSYM = np.array([[1.0, 2.0], [0.0, 1.0]])
WITH_NAN = np.array([[np.nan, 0.0], [0.0, 1.0]])


def raises_exactly(cls, fn, *args, match=None, **kwargs):
    """The call raises ``cls`` itself (no subclass, no JAX-internal error); returns the message."""
    with pytest.raises(Exception) as info:
        fn(*args, **kwargs)
    assert type(info.value) is cls, f"{type(info.value).__name__}: {info.value}"
    if match is not None:
        assert match in str(info.value)
    return str(info.value)


# (name of the bad argument, exception, A, B, Q, R, keywords) for care/dare/lqr/dlqr
BAD = [
    ("Q", ControlArgument, I2, I2, NONSYM, I2, {}),
    ("R", ControlArgument, I2, I2, I2, NONSYM, {}),
    ("Q", ControlArgument, I2, I2, WITH_NAN, I2, {}),
    ("A", ControlDimension, np.ones((2, 3)), B, I2, I1, {}),
    ("B", ControlDimension, I2, np.ones((3, 1)), I2, I1, {}),
    ("Q", ControlDimension, I2, B, np.eye(3), I1, {}),
    ("R", ControlDimension, I2, B, I2, I2, {}),
]
IDS = ["Q-asym", "R-asym", "Q-nan", "A-nonsquare", "B-rows", "Q-shape", "R-shape"]


@pytest.mark.parametrize("fn", [jpc.care, jpc.dare, jpc.lqr, jpc.dlqr], ids=lambda f: f.__name__)
@pytest.mark.parametrize("name, cls, a, b, q, r, kw", BAD, ids=IDS)
def test_bad_matrices_raise_python_controls_classes(fn, name, cls, a, b, q, r, kw):
    a = AD if (fn in (jpc.dare, jpc.dlqr) and a is I2) else a
    assert name in raises_exactly(cls, fn, a, b, q, r, **kw)


@pytest.mark.parametrize("fn", [jpc.care, jpc.dare], ids=lambda f: f.__name__)
@pytest.mark.parametrize("kw", [dict(S=np.ones((3, 1))), dict(E=np.eye(3)), dict(E=np.ones((2, 3)))],
                         ids=["S-shape", "E-shape", "E-nonsquare"])
def test_bad_cross_weight_or_descriptor_is_control_dimension(fn, kw):
    msg = raises_exactly(ControlDimension, fn, A, B, I2, I1, **kw)
    assert next(iter(kw)) in msg
    with pytest.raises(ControlDimension):      # as python-control itself
        getattr(control, fn.__name__)(A, B, I2, I1, **kw)


@pytest.mark.parametrize("fn", [jpc.lqr, jpc.dlqr], ids=lambda f: f.__name__)
def test_bad_cross_weight_N_to_lqr(fn):
    assert "N" in raises_exactly(ControlDimension, fn, AD, BD, I2, I1, np.ones((3, 1)))


@pytest.mark.parametrize("fn", [jpc.care, jpc.dare, jpc.lqr, jpc.dlqr], ids=lambda f: f.__name__)
def test_unknown_method(fn):
    raises_exactly(ControlArgument, fn, AD, BD, I2, I1, method="foo", match="Unknown method")


def test_place_bad_shapes_are_control_dimension():
    raises_exactly(ControlDimension, jpc.place, np.ones((2, 3)), B, [-1, -2])
    raises_exactly(ControlDimension, jpc.place, A, np.ones((3, 1)), [-1, -2])


def test_place_wrong_pole_count_several_inputs():
    raises_exactly(ValueError, jpc.place, A, I2, [-1.0, -2.0, -3.0])


def test_place_wrong_pole_count_single_input():
    raises_exactly(ValueError, jpc.place, A, B, [-1.0, -2.0, -3.0])


# ---- the top-level jflex functions: ValueError naming the argument ----------------------------

@pytest.mark.parametrize("fn", [jflex.lqr, jflex.dlqr], ids=["lqr", "dlqr"])
@pytest.mark.parametrize("name, cls, a, b, q, r, kw", BAD, ids=IDS)
def test_top_level_lqr_names_the_argument(fn, name, cls, a, b, q, r, kw):
    a = AD if (fn is jflex.dlqr and a is I2) else a
    with pytest.raises(ValueError, match=name):
        fn(a, b, q, r)


@pytest.mark.parametrize("fn", [jflex.lqr, jflex.dlqr], ids=["lqr", "dlqr"])
def test_top_level_lqr_bad_N(fn):
    with pytest.raises(ValueError, match="N"):
        fn(AD, BD, I2, I1, np.ones((3, 1)))


@pytest.mark.parametrize("name, a, b", [("A", np.ones((2, 3)), B), ("B", A, np.ones((3, 1))),
                                        ("A", np.array([[np.nan, 1.0], [0.0, 0.0]]), B)],
                         ids=["A-nonsquare", "B-rows", "A-nan"])
def test_top_level_place_names_the_argument(name, a, b):
    with pytest.raises(ValueError, match=name):
        jflex.place(a, b, [-1.0, -2.0])


def test_top_level_place_wrong_pole_count_several_inputs():
    with pytest.raises(ValueError, match="poles"):
        jflex.place(A, I2, [-1.0, -2.0, -3.0])


def test_top_level_place_wrong_pole_count_single_input():
    with pytest.raises(ValueError, match="poles"):
        jflex.place(A, B, [-1.0, -2.0, -3.0])


# ---- results on arrays against SciPy and python-control ---------------------------------------

def problem(seed, n=4, m=2, discrete=False):
    """A random controllable (A, B), Q ≻ 0, R ≻ 0, a cross weight S with [[Q, S], [Sᵀ, R]] ≻ 0,
    and a well-conditioned E."""
    g = np.random.default_rng(seed)
    a = g.normal(size=(n, n)) * (0.4 if discrete else 1.0)
    b = g.normal(size=(n, m))
    G, H = g.normal(size=(n, n)), g.normal(size=(m, m))
    q, r = G @ G.T + np.eye(n), H @ H.T + np.eye(m)
    s = 0.3 * g.normal(size=(n, m))
    e = np.eye(n) + 0.2 * g.normal(size=(n, n))
    assert np.linalg.eigvalsh(np.block([[q, s], [s.T, r]])).min() > 0.1
    assert np.linalg.matrix_rank(np.hstack([np.linalg.matrix_power(a, k) @ b for k in range(n)])) == n
    return a, b, q, r, s, e


def close(x, ref, rtol=1e-8):
    np.testing.assert_allclose(x, ref, rtol=rtol, atol=rtol * np.abs(ref).max())


def same_spectrum(L, ref):
    """Equal eigenvalue sets (the characteristic polynomials' coefficients: no fragile ordering)."""
    close(np.poly(np.asarray(L)), np.poly(np.asarray(ref)))


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("with_s, with_e", [(False, False), (True, False), (False, True), (True, True)])
def test_care_dare_equal_scipy(seed, with_s, with_e):
    for discrete, ours, ref in ((False, jpc.care, scipy.linalg.solve_continuous_are),
                                (True, jpc.dare, scipy.linalg.solve_discrete_are)):
        a, b, q, r, s, e = problem(seed, discrete=discrete)
        s, e = (s if with_s else None), (e if with_e else None)
        X, L, G = ours(a, b, q, r, S=s, E=e)
        # SciPy's balancing (the default) wrongly rejects these well-posed problems when e= is given
        close(X, ref(a, b, q, r, e=e, s=s, balanced=False))
        Ref, Sref = (np.eye(4) if e is None else e), (np.zeros(b.shape) if s is None else s)
        M = r + (b.T @ X @ b if discrete else 0.0)
        close(G, np.linalg.solve(M, b.T @ X @ (a if discrete else Ref) + Sref.T))
        same_spectrum(L, scipy.linalg.eigvals(a - b @ G, Ref))


@pytest.mark.parametrize("seed", [3, 4])
@pytest.mark.parametrize("ours, ref", [(jpc.lqr, control.lqr), (jpc.dlqr, control.dlqr)], ids=["lqr", "dlqr"])
def test_lqr_integral_action_equals_python_control(seed, ours, ref):
    a, b, _, _, _, _ = problem(seed, n=3, m=2, discrete=ours is jpc.dlqr)
    C = np.random.default_rng(seed + 10).normal(size=(1, 3))
    q, r = np.diag([1.0, 2.0, 3.0, 4.0]), np.diag([1.0, 0.5])
    K, S, E = ours(a, b, q, r, integral_action=C)
    Kr, Sr, Er = ref(a, b, q, r, integral_action=C)
    assert K.shape == (2, 4)
    close(K, Kr), close(S, Sr)
    same_spectrum(E, Er)


# ---- gradients against central finite differences ---------------------------------------------
# Step 1e-6 on O(1) data: truncation error O(h²) ~ 1e-12, and rounding of the solved values
# (accurate to ~1e-13 relative on these well-conditioned problems) divided by 2h is ~1e-7; so a
# relative agreement of 1e-5 leaves margin (these cases agree to ~1e-9) yet catches any wrong
# adjoint term, which would be off by O(1).

def directional(f, x, d, h=1e-6):
    return (f(x + h * d) - f(x - h * d)) / (2 * h)


def check_grad(f, x, d):
    """d/dh f(x + h d) by jax.grad (traced path) and by finite differences (NumPy path)."""
    g = np.asarray(jax.grad(lambda y: f(y))(jnp.asarray(x)))
    fd = directional(lambda y: float(f(np.asarray(y))), x, d)
    assert abs(np.sum(g * d) - fd) <= 1e-5 * abs(fd), (np.sum(g * d), fd)


def sym_direction(n, seed):
    D = np.random.default_rng(seed).normal(size=(n, n))
    return D + D.T


def test_grad_lqr_in_Q_and_A():
    a, b, q, r, _, _ = problem(5)
    check_grad(lambda Q: jnp.sum(jpc.lqr(a, b, Q, r)[0] ** 2), q, sym_direction(4, 1))
    check_grad(lambda M: jnp.sum(jpc.lqr(M, b, q, r)[0] ** 2), a, np.random.default_rng(2).normal(size=(4, 4)))


def test_grad_care_in_E():
    a, b, q, r, s, e = problem(6)
    W = np.random.default_rng(3).normal(size=(4, 4))
    check_grad(lambda M: jnp.sum(W * jpc.care(a, b, q, r, s, M)[0]), e, np.random.default_rng(4).normal(size=(4, 4)))


def test_grad_dare_in_A():
    a, b, q, r, _, _ = problem(7, discrete=True)
    W = np.random.default_rng(5).normal(size=(4, 4))
    check_grad(lambda M: jnp.sum(W * jpc.dare(M, b, q, r)[0]), a, np.random.default_rng(6).normal(size=(4, 4)))


def test_grad_single_input_place_in_A():
    a, b, _, _, _, _ = problem(8, n=4, m=1)
    poles = np.array([-1.0, -2.0, -1.5 + 1.0j, -1.5 - 1.0j])
    W = np.random.default_rng(7).normal(size=(1, 4))
    check_grad(lambda M: jnp.sum(W * jpc.place(M, b, poles)), a, np.random.default_rng(8).normal(size=(4, 4)))


# ---- several-input place -----------------------------------------------------------------------

def test_place_several_inputs_refused_under_jit():
    a, b, _, _, _, _ = problem(9)
    with pytest.raises(ValueError, match="several inputs"):
        jax.jit(lambda M: jpc.place(M, b, [-1.0, -2.0, -3.0, -4.0]))(jnp.asarray(a))


def test_place_several_inputs_eigenvalues():
    a, b, _, _, _, _ = problem(9)
    poles = np.array([-1.0, -2.0, -3.0, -4.0])
    K = jpc.place(a, b, poles)
    assert isinstance(K, np.ndarray) and K.shape == (2, 4)
    got = np.sort_complex(np.linalg.eigvals(a - b @ K))
    close(got, np.sort(poles))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        Kc = control.place(a, b, poles)
    close(got, np.sort_complex(np.linalg.eigvals(a - b @ Kc)))


@pytest.mark.parametrize("fn", [jflex.care, jflex.dare], ids=["care", "dare"])
@pytest.mark.parametrize("name, q, r", [("Q", np.array([[1.0, 2.0], [0.0, 1.0]]), I1), ("R", I2, np.array([[-1.0]])),
                                        ("Q", np.ones((3, 3)), I1), ("Q", np.array([[np.nan, 0.0], [0.0, 1.0]]), I1)],
                         ids=["Q-asymmetric", "R-not-definite", "Q-shape", "Q-nan"])
def test_top_level_care_dare_name_the_argument(fn, name, q, r):
    with pytest.raises(ValueError, match=f"{fn.__name__}: {name}"):
        fn(AD, BD, q, r)
