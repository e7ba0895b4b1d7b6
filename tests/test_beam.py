"""Lumped beams converge to Euler–Bernoulli; `jflex modes`; the beam config boundary."""

import json

import numpy as np
import pytest

import jflex
from jflex.plant._beam import beam_plant, clamped_free_frequencies, natural_modes
from jflex.cli import main

L, EI, RHO_A = 2.0, 10.0, 0.05


def errors(n):
    w = natural_modes(beam_plant(L, EI, RHO_A, n), fixed_base=True, gravity=False)[0][:3]
    ex = clamped_free_frequencies(L, EI, RHO_A)
    return np.abs(w - ex) / ex


def test_first_three_frequencies_within_half_a_percent_at_20_links():
    assert np.all(errors(20) < 5e-3), errors(20)


def test_convergence_is_second_order():
    e10, e20, e40 = errors(10), errors(20), errors(40)
    assert np.all(e40 < e20) and np.all(e20 < e10)
    order = np.log2(e20 / e40)
    assert np.all((order > 1.8) & (order < 2.3)), order


def test_clamped_free_reference_values():
    # (β₁L)² = 3.5160 for the first clamped–free mode, a textbook figure
    np.testing.assert_allclose(clamped_free_frequencies(1.0, 1.0, 1.0)[0], 3.5160, rtol=1e-4)


def test_two_link_modes_equal_the_paper_model(paper):
    _, plant, model, _ = paper
    w, zeta, shapes, n_rigid, n_unstable = natural_modes(plant)
    np.testing.assert_allclose(w, [5.88602, 638.92459], rtol=1e-6)
    assert n_rigid == 1 and n_unstable == 0 and np.all(zeta == 0)
    eig = np.sort(np.abs(np.linalg.eigvals(np.asarray(model.A)).imag))[2::2]
    np.testing.assert_allclose(w, eig, rtol=1e-9)


def test_gravity_beating_the_springs_is_reported_unstable():
    soft = jflex.make_plant(1.0, [0.05, 0.05], [1, 1], [0.1, 500])
    *_, n_unstable = natural_modes(soft, fixed_base=True)
    assert n_unstable == 1


def test_jflex_modes_json(tmp_path):
    cfg = tmp_path / "beam.toml"
    cfg.write_text(f"[plant.beam]\nlength = {L}\nEI = {EI}\nrho_A = {RHO_A}\nn_links = 20\n")
    out = tmp_path / "m.json"
    png = tmp_path / "m.png"
    assert main(["modes", "--config", str(cfg), "--fixed-base", "--no-gravity", "--json", str(out), "--plot", str(png)]) == 0
    res = json.loads(out.read_text())
    assert res["omega_n"] == sorted(res["omega_n"]) and len(res["zeta"]) == len(res["omega_n"]) == 20
    np.testing.assert_allclose(res["omega_n"][:3], clamped_free_frequencies(L, EI, RHO_A), rtol=5e-3)
    assert png.stat().st_size > 1000


@pytest.mark.parametrize("item,word", [("plant.beam.EI=0.0", "EI"), ("plant.beam.rho_A=-1.0", "rho_A"),
                                       ("plant.beam.length=0", "length"), ("plant.beam.n_links=0", "n_links"),
                                       ("plant.beam.colour=1", "unknown config key")])
def test_bad_beam_is_refused_in_one_line(tmp_path, cli_error, item, word):
    cfg = tmp_path / "beam.toml"
    cfg.write_text(f"[plant.beam]\nlength = {L}\nEI = {EI}\nrho_A = {RHO_A}\nn_links = 4\n")
    assert word in cli_error(["modes", "--config", str(cfg), "--set", item])
