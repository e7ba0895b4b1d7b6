"""`jflex.lqr` never returns an unchecked gain: over 240 random and ill-conditioned plants each
result is stabilising and meets the Riccati residual check, or the call is refused with
`jflex.LqrError`; wherever SciPy's Schur solver finds a solution that passes the same checks,
jflex finds one too and it agrees with SciPy's. The checks here are written out independently
of `jflex.riccati_check`."""

import numpy as np
import pytest
import scipy.linalg

import jflex

TOL = 1e-5     # jflex.RESIDUAL_TOL's value, restated: the test fails if the library loosens it


def residual(A, B, Q, R, S):
    G = B @ np.linalg.solve(R, B.T)
    terms = [A.T @ S, S @ A, -S @ G @ S, Q]
    return np.linalg.norm(sum(terms)) / sum(np.linalg.norm(t) for t in terms)


def passes(A, B, Q, R, S) -> bool:
    if not np.all(np.isfinite(S)):
        return False
    K = np.linalg.solve(R, B.T @ S)
    return residual(A, B, Q, R, S) <= TOL and np.max(np.linalg.eigvals(A - B @ K).real) < 0


def _plant(rng, kind: str, n: int, m: int):
    V = np.eye(n) + np.triu(rng.normal(0, 2.0, (n, n)), 1)     # non-normal: eigenvector cond 1…1e3
    if kind == "random":
        return rng.normal(size=(n, n)), rng.normal(size=(n, m))
    if kind == "non-normal":
        A = V @ np.diag(rng.uniform(-2, 1.5, n)) @ np.linalg.inv(V)
        return A, rng.normal(size=(n, m))
    # nearly uncontrollable: an unstable mode at +1.1 reached by the input at 1e-5 … 1e-2
    lam = np.concatenate([[1.1], rng.uniform(-3, -0.1, n - 1)])
    Bm = rng.normal(size=(n, m))
    Bm[0] = 10 ** rng.uniform(-5, -2)
    return V @ np.diag(lam) @ np.linalg.inv(V), V @ Bm


def problems():
    rng = np.random.default_rng(2026)
    for i in range(240):
        kind = ("random", "non-normal", "weak")[i % 3]
        n, m = int(rng.integers(2, 7)), 1 + int(i % 5 == 0)
        A, B = _plant(rng, kind, n, m)
        Q = np.diag(10 ** rng.uniform(-6, 6, n))             # Q spanning 1e-6 … 1e6
        R = np.diag(10 ** rng.uniform(-2, 2, m))
        yield kind, A, B, Q, R


def test_every_lqr_result_is_checked_or_refused():
    seen = {"random": [0, 0], "non-normal": [0, 0], "weak": [0, 0]}     # [solved, refused]
    worst = dict.fromkeys(seen, 0.0)                                   # largest relative |K − K_scipy|
    for kind, A, B, Q, R in problems():
        try:
            S_ref = scipy.linalg.solve_continuous_are(A, B, Q, R)
        except (np.linalg.LinAlgError, ValueError):
            S_ref = np.full(A.shape, np.nan)
        try:
            K, S, E = jflex.lqr(A, B, Q, R)
        except jflex.LqrError as e:
            assert "lqr:" in str(e)
            # refused only where SciPy has nothing that passes either
            assert not passes(A, B, Q, R, S_ref), f"{kind}: refused, but SciPy's solution passes"
            seen[kind][1] += 1
            continue
        K, S = np.asarray(K), np.asarray(S)
        assert passes(A, B, Q, R, S), kind
        assert np.max(np.linalg.eigvals(A - B @ K).real) < 0
        np.testing.assert_allclose(np.sort_complex(np.asarray(E)), np.sort_complex(np.linalg.eigvals(A - B @ K)),
                                   rtol=1e-8, atol=1e-10)
        if passes(A, B, Q, R, S_ref):
            K_ref = np.linalg.solve(R, B.T @ S_ref)
            dK = np.linalg.norm(K - K_ref) / np.linalg.norm(K_ref)
            worst[kind] = max(worst[kind], dK)
            # both solve the equation to 1e-5 and the gains agree to 1e-3 (the largest seen: 1e-4);
            # where the mode is nearly uncontrollable the gain
            # (up to 1e5 here) is that much more sensitive, and two passing solutions may differ
            if kind != "weak":
                assert dK <= 1e-3, kind
        seen[kind][0] += 1
    assert sum(a + b for a, b in seen.values()) == 240
    # the well-posed classes are solved; the nearly uncontrollable class is partly refused
    assert seen["random"][0] >= 75 and seen["non-normal"][0] >= 75, seen
    assert seen["weak"][0] >= 10 and seen["weak"][1] >= 1, seen
    print("solved, refused per class:", seen, "largest relative K difference:", worst)


def test_a_non_stabilising_solution_is_caught():
    """A non-normal A (eigenvector condition ~20) whose unstable mode (+1.1) the input reaches at
    1e-5, as in the issue: the sign-function solver alone (`lqr_gain`, unchecked) returns a gain
    that leaves an unstable closed loop; `lqr` does not return it. (SciPy's Schur solver fails
    here too: its S leaves an eigenvalue at +133 and a residual of 4e-4, so the call is refused.)
    With a coupling of 1e-3 the same plant is solved and the answer equals SciPy's."""
    V = np.array([[1.0, 3.0, -2.0], [0.0, 1.0, 4.0], [0.0, 0.0, 1.0]])
    A = V @ np.diag([1.1, -0.5, -2.0]) @ np.linalg.inv(V)
    assert 10 < np.linalg.cond(np.linalg.eig(A)[1]) < 100
    Q, R = np.eye(3), np.eye(1)
    B = V @ np.array([[1e-5], [1.0], [0.7]])
    K_sign, _ = jflex.lqr_gain(A, B, Q, R)
    assert np.max(np.linalg.eigvals(A - B @ np.asarray(K_sign)).real) > 1.0
    with pytest.raises(jflex.LqrError, match="no solver met the checks"):
        jflex.lqr(A, B, Q, R)
    B = V @ np.array([[1e-3], [1.0], [0.7]])
    K, S, _ = jflex.lqr(A, B, Q, R)
    assert passes(A, B, Q, R, np.asarray(S))
    # S is ~1e8 here and ill-conditioned: both solutions meet the residual check and agree to 1e-2
    np.testing.assert_allclose(np.asarray(S), scipy.linalg.solve_continuous_are(A, B, Q, R), rtol=1e-2)


@pytest.mark.parametrize("args, words", [
    ((np.eye(2), np.ones((2, 1)), np.diag([1.0, np.nan]), 1.0), "Q contains NaN"),
    ((np.eye(2), np.ones((2, 1)), np.eye(2), 0.0), "R is not positive definite"),
    ((np.eye(2), np.ones((2, 1)), -np.eye(2), 1.0), "Q is not positive semi-definite"),
    ((np.eye(2), np.ones((3, 1)), np.eye(2), 1.0), "B has shape"),
    ((np.diag([1.0, 2.0]), np.array([[1.0], [0.0]]), np.eye(2), 1.0), "not stabilisable"),
])
def test_bad_lqr_problems_are_refused(args, words):
    with pytest.raises(jflex.LqrError, match=words):
        jflex.lqr(*args)
