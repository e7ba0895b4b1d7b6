"""`jflex.python_control.stability_margins` against python-control's on 200 random SISO loops
(continuous and discrete, stable and unstable, L(0) of both signs), and the loops the issue
found wrong; MIMO `place` against `control.place` on 100 random systems.

Where the two disagree the test names who is wrong by the defining equation, evaluated by
python-control's own `evalfr`: a gain crossover must have |L| = 1, a phase crossover Im L = 0,
a stability margin is the smallest |1 + L| (a smaller value at our frequency shows theirs is
not it), and a discrete loop's frequencies lie in [0, π/T] (python-control's search runs to
2π/T and returns aliases of the frequency beyond Nyquist). Anything else fails."""

import warnings

import control as ct
import numpy as np
import pytest

import jflex
import jflex.python_control as jpc


def _close(a, b, rtol=1e-6):
    a, b = float(a), float(b)
    if np.isnan(a) or np.isnan(b):
        return np.isnan(a) and np.isnan(b)
    if np.isinf(a) or np.isinf(b):
        return a == b
    return abs(a - b) <= rtol * max(abs(a), abs(b), 1e-12)


def _resp(L, w):
    return complex(ct.evalfr(L, np.exp(1j * w * L.dt) if L.dt else 1j * w))


def _alias(w, dt):
    ws = 2 * np.pi / dt
    w = w % ws
    return ws - w if w > ws / 2 else w


def _random_loops(count=200):
    rng = np.random.default_rng(0)
    np.random.seed(0)                       # ct.rss / ct.drss draw from NumPy's global state
    for i in range(count):
        n, discrete = int(rng.integers(1, 7)), i % 2 == 1
        sys = ct.drss(n, 1, 1) if discrete else ct.rss(n, 1, 1)
        A = sys.A.copy()
        if i % 4 >= 2:                      # unstable: poles pushed out of the disc / half-plane
            A = A * 1.3 if discrete else A + 0.5 * np.eye(n) * rng.uniform(0.2, 1)
        k = rng.choice([-1, 1]) * 10 ** rng.uniform(-1, 1)
        dt = float(rng.choice([0.01, 0.1, 1.0])) if discrete else 0
        yield ct.ss(A, sys.B, k * sys.C, k * sys.D, dt)


def _verdict(L, j, ref, got):
    """Why python-control's value j (0 gm, 1 pm, 2 sm) and its frequency differ from ours."""
    wr, wg = ref[3 + j], got[3 + j]
    if _close(ref[j], got[j]) and _close(wr, wg):
        return "equal"
    if j == 2 and L.dt and _close(ref[j], got[j]) and _close(_alias(wr, L.dt), wg):
        return "theirs beyond Nyquist"
    if j == 2 and np.isfinite(wr) and abs(1 + _resp(L, wg)) < abs(1 + _resp(L, wr)) * (1 - 1e-12):
        return "theirs not the minimum"
    if j == 1 and np.isfinite(wr) and abs(abs(_resp(L, wr)) - 1) > 1e-6:
        return "theirs not |L| = 1"
    if j == 0 and np.isfinite(wr) and abs(_resp(L, wr).imag) > 1e-6 * abs(_resp(L, wr)):
        return "theirs not real"
    return f"unexplained: {ref} against {got}"


def test_margins_equal_python_control_on_200_random_loops():
    verdicts, signs = {}, set()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")      # python-control's own fallback warnings
        for L in _random_loops():
            ref, got = ct.stability_margins(L), jpc.stability_margins(L)
            signs.add((bool(L.dt), np.sign(_resp(L, 0.0).real), jpc.closed_loop(L)))
            for j in range(3):
                v = _verdict(L, j, ref, got)
                verdicts[v] = verdicts.get(v, 0) + 1
    unexplained = [v for v in verdicts if v.startswith("unexplained")]
    assert not unexplained, unexplained
    assert verdicts["equal"] >= 0.85 * 600, verdicts
    assert len(signs) == 8, signs            # every kind: time base × sign of L(0) × stability
    print(verdicts)


def test_the_loops_the_issue_found_wrong():
    s = ct.tf("s")
    gm, pm, sm, wpc, wgc, wms = jpc.stability_margins(-2 / (s + 1))
    assert gm == pytest.approx(0.5, rel=1e-12) and wpc == 0.0          # the crossover at ω = 0
    assert not jpc.closed_loop(-2 / (s + 1))
    for L in (25 / (s**3 + 10 * s**2 + 10 * s + 10), (s + 0.1) / (s * (s + 1))):   # on grid points once
        ref = ct.stability_margins(L)
        assert all(_close(a, b, 1e-9) for a, b in zip(jpc.stability_margins(L), ref))
    Ld = ct.sample_system(ct.tf([2], [1, 3, 2, 0]), 0.01)
    with pytest.warns(UserWarning, match="numerical inaccuracy"):       # python-control's fallback
        gm = jpc.stability_margins(Ld)[0]
    assert gm == pytest.approx(2.955761, rel=1e-6)                       # margin_test.py's value
    m = jflex.stability_margins(ct.ss(Ld))
    assert 20 * np.log10(2.955761) == pytest.approx(m["gain_margin_db"], rel=1e-6)
    assert m["closed_loop_stable"]


def test_a_loop_too_ill_conditioned_for_the_modal_form():
    """Two nearly equal poles (eigenvector condition ≈ 1e8): the grid's fast modal evaluation
    fails its check and the disk margin comes from solves; it equals python-control's."""
    A = np.array([[-1.0, 1e8], [0.0, -1.0 - 1e-7]])
    B, C = np.array([[0.0], [1.0]]), np.array([[1e-8, 0.0]])
    L = ct.ss(A, B, 3.0 * C, 0.0)
    w = np.logspace(-3, 3, 200001)
    assert jflex.stability_margins(L)["disk_margin"] == pytest.approx(float(ct.disk_margins(L, w)[0]), rel=1e-6)


@pytest.mark.parametrize("m", [2, 3])
def test_mimo_place_equals_python_control_on_100_systems(m):
    """Placed poles equal python-control's to 1e-8 relative wherever python-control's meet the
    wanted poles to 1e-8; where they do not (SciPy's Tits–Yang iteration stops at up to 8e-7 on
    some of these), ours are the closer to the wanted poles. The eigenvectors are no worse
    conditioned, to 1e-5 relative (the Newton correction of K moves them at that order)."""
    rng = np.random.default_rng(m)
    theirs_off = 0
    for _ in range(50):
        n = int(rng.integers(m + 1, 7))
        A, B = rng.normal(size=(n, n)), rng.normal(size=(n, m))
        poles = -np.sort(rng.uniform(0.5, 5.0, n))           # descending, as the sorted eigenvalues
        K, Kc = jpc.place(A, B, poles), ct.place(A, B, poles)
        mine, theirs = (np.sort(np.linalg.eigvals(A - B @ k).real)[::-1] for k in (K, Kc))
        err_mine, err_theirs = (np.max(np.abs(x - poles) / np.abs(poles)) for x in (mine, theirs))
        assert err_mine <= 1e-8, err_mine
        if err_theirs <= 1e-8:
            np.testing.assert_allclose(mine, theirs, rtol=2e-8)
        else:
            theirs_off += 1
            assert err_mine < err_theirs
        Xm, Xc = np.linalg.eig(A - B @ K)[1], np.linalg.eig(A - B @ Kc)[1]
        assert np.linalg.cond(Xm) <= np.linalg.cond(Xc) * (1 + 1e-5)
    print(f"m = {m}: python-control's placement misses the poles by more than 1e-8 on {theirs_off} of 50")


def test_a_placement_that_misses_is_refused():
    """Nearly uncontrollable (cond(ctrb) ≈ 1e12): the gain is computed but the eigenvalues of
    A − BK miss the wanted poles by more than 1e-6 of their scale, and place says so."""
    eps = 1e-12
    A = np.array([[1.0, 0.0], [0.0, 1.0 + eps]])
    B = np.array([[1.0], [1.0]])
    with pytest.raises(ValueError, match="pole placement failed"):
        jflex.place(A, B, [-1.0, -2.0])


def test_the_bode_phase_is_continuous_and_the_responses_own():
    """The phase from the zeros' and poles' angles equals the grid-unwrapped phase on a loop the
    grid resolves, and on the paper's observer loop (undamped plant modes) it stays a phase of
    L(jω) (mod 360°) while never jumping by a turn between neighbouring points."""
    from jflex.synthesis._loop_margins import as_loop, response, unwrapped_phase_deg
    from jflex.synthesis._margins import _loop_matrices

    s = ct.tf("s")
    L = ct.ss(5 * (s + 1) / (s * (s**2 + 0.4 * s + 4) * (s + 10)))
    w = np.logspace(-2, 3, 100001)
    loop = as_loop(L.A, L.B, L.C, L.D)
    grid = np.degrees(np.unwrap(np.angle(response(loop, w))))
    mine = unwrapped_phase_deg(loop, w)
    np.testing.assert_allclose(mine - mine[0], grid - grid[0], atol=1e-9)
    assert -360 < mine[0] <= 0
    d = jflex.design_from_config(jflex.resolve_config())
    paper = as_loop(*_loop_matrices(d, jflex.linearize(d.plant), observer=True))
    w = np.logspace(-1, 3.5, 4000)
    ph = unwrapped_phase_deg(paper, w)
    turns = (ph - np.degrees(np.angle(response(paper, w)))) / 360.0
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-9)
    assert np.max(np.abs(np.diff(ph))) < 200.0           # a resonance's half turn, never a whole one
