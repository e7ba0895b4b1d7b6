"""Co-design (issue 18): the shaper's impulses as tuned parameters, their gradient through the
rollout, the start from the design's modes, replay as case ``tuned``, and the boundary.
Short horizons (3.2 s: the paper's two-mode move settles at 2.87 s)."""

import json

import jax
import numpy as np
import pytest

import jflex
import tuning
from jflex.cli import main
from tuning._shaper import PAD_AMPLITUDE, initial_shaper, params_shaper, shaper_params

# the start (ZVD ⊗ ZV, 3.47 s) is longer than the 3.2 s horizon: its bound is set beyond it
SHORT = ["simulation.t_final=3.2", "tuning.t_final=3.2", "tuning.shaper.max_duration=3.0"]
SHAPER = 'tuning.tune=["shaper"]'


def _zv(wn, z):
    """ZV and ZVD written out (Singer & Seering), independent of jflex.shaping."""
    K = np.exp(-z * np.pi / np.sqrt(1 - z * z))
    half = np.pi / (wn * np.sqrt(1 - z * z))
    return (np.array([1, K]) / (1 + K), np.array([0, half]),
            np.array([1, 2 * K, K * K]) / (1 + K) ** 2, np.array([0, half, 2 * half]))


def test_every_parameter_value_is_a_valid_shaper():
    rng = np.random.default_rng(3)
    D = 2.5
    for n in [2, 7, 32] * 60:             # three sizes: the eager ops compile once each
        p = {"shaper_logits": rng.normal(0, 5, n), "shaper_gaps": rng.normal(0, 3, n)}
        s = params_shaper(p, D)
        A, t = np.asarray(s.amplitudes), np.asarray(s.times)
        assert A.shape == t.shape == (n,)
        assert np.all(A >= 0) and abs(A.sum() - 1) < 1e-12
        assert t[0] == 0 and np.all(np.diff(t) > 0) and t[-1] < D
        # the parametrisation inverts: parameters of the shaper give the shaper back
        back = params_shaper(shaper_params(s, D), D)
        np.testing.assert_allclose(np.asarray(back.amplitudes), A, rtol=1e-9, atol=1e-300)
        np.testing.assert_allclose(np.asarray(back.times), t, rtol=1e-9, atol=1e-12)


def test_the_start_is_zvd_and_zv_on_the_lowest_modes_padded(paper):
    _, _, model, d = paper
    # the two lowest modes of A − BK, by NumPy's eigenvalues (not jflex's mode code)
    lam = np.linalg.eigvals(np.asarray(model.A) - np.asarray(model.B) @ np.asarray(d.K).reshape(1, -1))
    lam = sorted((v for v in lam if v.imag > 0), key=abs)[:2]
    (a1, t1, A1, T1), (a2, t2, A2, T2) = [_zv(abs(v), -v.real / abs(v)) for v in lam]
    # 7 impulses: ZVD on mode 1 and ZV on mode 2 (3 × 2 = 6; ZVD on both would be 9), one pad
    want_A = (A1[:, None] * a2[None, :]).ravel()
    want_t = (T1[:, None] + t2[None, :]).ravel()
    order = np.argsort(want_t)
    s = initial_shaper("modes", d, 2, 7, 5.0, model)
    A, t = np.asarray(s.amplitudes), np.asarray(s.times)
    pad = np.flatnonzero(np.isclose(A, PAD_AMPLITUDE, rtol=1e-12))
    assert pad.size == 1
    keep = np.delete(np.arange(7), pad)
    np.testing.assert_allclose(A[keep], want_A[order] * (1 - PAD_AMPLITUDE), rtol=1e-10)
    np.testing.assert_allclose(t[keep], want_t[order], rtol=1e-10, atol=1e-12)
    gaps = np.diff(want_t[order])           # the pad halves the longest gap
    i = int(np.argmax(gaps))
    assert t[pad[0]] == pytest.approx(0.5 * (want_t[order][i] + want_t[order][i + 1]), rel=1e-12)
    # nine impulses: ZVD on both modes, no pad
    s9 = initial_shaper("modes", d, 2, 9, 5.0, model)
    want9_t = (T1[:, None] + T2[None, :]).ravel()
    o9 = np.argsort(want9_t)
    np.testing.assert_allclose(np.asarray(s9.amplitudes), (A1[:, None] * A2[None, :]).ravel()[o9], rtol=1e-10)
    np.testing.assert_allclose(np.asarray(s9.times), want9_t[o9], rtol=1e-10, atol=1e-12)
    with pytest.raises(ValueError, match="tuning.shaper.impulses = 3 is too few"):
        initial_shaper("modes", d, 2, 3, 5.0, model)
    # a bound shorter than ZVD ⊗ ZV (3.47 s) but longer than ZV ⊗ ZV (2.00 s): ZV on both
    s2 = initial_shaper("modes", d, 2, 9, 2.5, model)
    want2_t = (t1[:, None] + t2[None, :]).ravel()
    o2 = np.argsort(want2_t)
    keep2 = ~np.isclose(np.asarray(s2.amplitudes), PAD_AMPLITUDE, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(s2.amplitudes)[keep2],
                               (a1[:, None] * a2[None, :]).ravel()[o2] * (1 - 5 * PAD_AMPLITUDE), rtol=1e-10)
    np.testing.assert_allclose(np.asarray(s2.times)[keep2], want2_t[o2], rtol=1e-10, atol=1e-12)


def test_shaper_gradient_through_the_rollout_equals_finite_differences():
    problem = tuning.make_problem(jflex.resolve_config(sets=SHORT + [SHAPER]))
    loss = tuning.make_loss(problem)
    p0 = tuning.start_params(problem)
    assert set(p0) == {"shaper_logits", "shaper_gaps"}
    (value, m), grad = jax.jit(jax.value_and_grad(loss, has_aux=True))(p0)
    f = jax.jit(lambda p: loss(p)[0])
    # a step of 1e-5 in a log-gap moves the later impulses by ≤ 10 µs: a step that carries an
    # impulse across a grid point sees the small jump of the derivative there (the AB2
    # remainder), which at 1e-4 shows as 0.2 % on ("shaper_gaps", 0) while 1e-3 and 1e-5 agree
    # with the gradient to 1e-5
    eps = 1e-5
    for key, i in [("shaper_logits", 0), ("shaper_logits", 3), ("shaper_gaps", 0), ("shaper_gaps", 2)]:
        def shifted(e):
            return float(f({**p0, key: p0[key].at[i].add(e)}))
        fd = (shifted(eps) - shifted(-eps)) / (2 * eps)
        ad = float(grad[key][i])
        assert abs(ad - fd) <= 1e-3 * abs(fd) + 1e-5, (key, i, ad, fd)
    assert float(np.max(np.abs(grad["shaper_gaps"]))) > 0.1   # the impulse times do move the objective


def test_tuned_shaper_replays_in_reproduce_and_sweep(tmp_path):
    out, toml = tmp_path / "t.json", tmp_path / "t.toml"
    # zero steps: the start shaper, through the JSON, the written config and the replay
    assert main(["tune", *sum([["--set", s] for s in SHORT + ['tuning.tune=["R", "shaper"]']], []),
                 "--steps", "0", "--no-progress", "--json", str(out), "--write-config", str(toml)]) == 0
    res = json.loads(out.read_text())
    sh = res["shaper"]
    assert len(sh["amplitudes"]) == len(sh["times"]) == 7 and sh["duration"] == sh["times"][-1]
    written = jflex.resolve_config(toml)["shaper"]
    np.testing.assert_allclose(written["amplitudes"], sh["amplitudes"], rtol=1e-12)
    rep = tmp_path / "r.json"
    assert main(["reproduce", "--config", str(toml), "--no-plots", "--json", str(rep)]) == 0
    table = json.loads(rep.read_text())["table4"]
    assert set(table) == {"unshaped", "one_mode", "two_mode", "three_mode", "tuned"}
    assert set(table["tuned"]) == set(table["two_mode"])
    assert table["tuned"]["t_s"] == pytest.approx(res["after"]["t_s"], rel=1e-9)
    sw = tmp_path / "s.json"
    assert main(["sweep", "--config", str(toml), "--case", "tuned", "--vary", "plant.cart_mass=-5%:+5%",
                 "--samples", "2", "--chunk", "2", "--no-progress", "--json", str(sw)]) == 0
    assert json.loads(sw.read_text())["case"] == "tuned"


def test_paper_shaper_as_tuned_case_equals_two_mode(tmp_path, paper):
    """A [shaper] holding Table III's ZVD ⊗ ZVD (the paper's printed 4 digits) reproduces the
    two-mode column to the precision of those digits."""
    cfg, _, _, d = paper
    amp1, t1 = [0.9183, 0.0799, 0.0017], [0.0, 1.4694, 2.9387]
    amp2, t2 = [0.2792, 0.4984, 0.2224], [0.0, 0.5350, 1.0701]
    A = (np.array(amp1)[:, None] * np.array(amp2)[None, :]).ravel()
    t = (np.array(t1)[:, None] + np.array(t2)[None, :]).ravel()
    cfg = {**cfg, "shaper": {"amplitudes": list(A / A.sum()), "times": list(t)},
           "simulation": {**cfg["simulation"], "t_final": 3.2}}
    tuned = jflex.summary(jflex.simulate_jit(jflex.experiment(cfg, "tuned", d))[0])
    two = jflex.summary(jflex.simulate_jit(jflex.experiment(cfg, "two_mode", d))[0])
    for k in ("theta1_max_deg", "u_max", "dx_max", "dtheta1_max"):
        assert tuned[k] == pytest.approx(two[k], rel=2e-3), k


@pytest.mark.parametrize("argv,expected", [
    (["sweep", "--case", "tuned", "--vary", "plant.cart_mass=-5%:+5%", "--samples", "2"], "case 'tuned' needs"),
    (["tune", "--set", SHAPER, "--set", "tuning.shaper.impulses=0"], "tuning.shaper.impulses"),
    (["tune", "--set", SHAPER, "--set", "tuning.shaper.impulses=1"], "tuning.shaper.impulses"),
    (["tune", "--set", SHAPER, "--set", "tuning.shaper.impulses=7.5"], "tuning.shaper.impulses"),
    (["tune", "--set", SHAPER, "--set", "tuning.shaper.impulses=\"7\""], "tuning.shaper.impulses"),
    (["tune", "--set", SHAPER, "--set", "tuning.shaper.max_duration=0"], "tuning.shaper.max_duration"),
    (["tune", "--set", SHAPER, "--set", "tuning.shaper.init=\"tests\""], "tuning.shaper.init"),
    (["tune", "--set", SHAPER, "--set", "tuning.shaper.impulses=33"], "tuning.shaper.impulses"),
    (["tune", "--set", SHAPER, "--set", "tuning.shaper.impulses=3"], "tuning.shaper.impulses = 3 is too few"),
    (["tune", "--set", SHAPER, "--set", "tuning.shaper.init=\"zvd\""], "tuning.shaper.init"),
    (["tune", "--set", SHAPER, "--set", "tuning.shaper.init=\"missing.json\""], "missing.json"),
    (["tune", "--set", SHAPER, "--set", "tuning.shaper.max_duration=-1"], "tuning.shaper.max_duration"),
    (["tune", "--set", SHAPER, "--set", "tuning.shaper.max_duration=1.0"], "not longer than the start"),
    (["tune", "--set", SHAPER, "--set", "tuning.t_final=1.5"], "not longer than the start"),
    (["tune", "--set", SHAPER, "--set", "tuning.case=\"unshaped\""], "tuning.case = 'unshaped'"),
    (["reproduce", "--set", "shaper.amplitudes=[0.5, 0.6]", "--set", "shaper.times=[0, 1]"], "sum to 1.1"),
    (["reproduce", "--set", "shaper.amplitudes=[1.0]", "--set", "shaper.times=[0, 1]"], "[shaper]"),
    (["reproduce", "--set", "shaper.amplitudes=[1.0]", "--set", "shaper.times=[-1]"], "[shaper]"),
    (["reproduce", "--set", "shaper.amplitudes=[1.0]", "--set", "shaper.times=[nan]"], "[shaper]"),
    (["reproduce", "--set", "shaper.amplitudes=\"a\"", "--set", "shaper.times=[0]"], "shaper.amplitudes"),
])
def test_bad_codesign_input_is_one_line(argv, expected, cli_error):
    assert expected in cli_error(argv + (["--steps", "1"] if argv[0] == "tune" else []))


def test_the_start_from_a_jflex_shaper_file(tmp_path, paper):
    _, _, model, d = paper
    path = tmp_path / "zv.json"
    assert main(["shaper", "zv", "--omega-n", "2.0", "--zeta", "0.1", "--json", str(path)]) == 0
    a, t, _, _ = _zv(2.0, 0.1)
    s = initial_shaper(str(path), d, 2, 4, 5.0, model)     # the file's two impulses and two pads
    A, T = np.asarray(s.amplitudes), np.asarray(s.times)
    assert A.size == 4 and np.count_nonzero(np.isclose(A, PAD_AMPLITUDE, rtol=1e-12)) == 2
    keep = ~np.isclose(A, PAD_AMPLITUDE, rtol=1e-12)
    np.testing.assert_allclose(A[keep], a * (1 - 2 * PAD_AMPLITUDE), rtol=1e-12)
    np.testing.assert_allclose(T[keep], t, rtol=1e-12)
    assert np.all(np.diff(T) > 0) and abs(A.sum() - 1) < 1e-12
    with pytest.raises(ValueError, match="fewer than the start shaper's 2 impulses"):
        initial_shaper(str(path), d, 2, 1, 5.0, model)


@pytest.mark.parametrize("content", [None, b"\xff\xfe not text", b'{"amplitudes": [1.0]}', b"[1, 2]"])
def test_unreadable_init_file_is_one_line(content, tmp_path, cli_error):
    path = tmp_path / "start.json"
    if content is None:
        path.mkdir()                        # a folder by that name
    else:
        path.write_bytes(content)
    line = cli_error(["tune", "--set", SHAPER, "--set", f"tuning.shaper.init=\"{path}\"", "--steps", "1"])
    assert "tuning.shaper.init" in line and str(path) in line


def test_resume_with_the_shaper_tuned_equals_uninterrupted(interrupted_and_resumed):
    tuner = tuning.Tuner(jflex.resolve_config(sets=SHORT + ['tuning.tune=["R", "shaper"]', "tuning.t_final=1.0",
                                                            "tuning.shaper.max_duration=4.0"]), steps=8)
    full, resumed = interrupted_and_resumed(tuner, at=4)
    assert resumed.history == full.history          # bit for bit, every step
    for key in ("shaper_logits", "shaper_gaps", "log_r"):
        np.testing.assert_array_equal(resumed.params[key], full.params[key])
    assert resumed.config == full.config and "shaper" in full.config
    assert tuner.traces == 1
