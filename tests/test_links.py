"""The pipeline for N links (issue 8): automatic weights, design, rollout and sweep on beams."""

import jax
import numpy as np
import pytest

import jflex
from jflex.runs import _sweep
from jflex.configuration._config import auto_poles, auto_Q


def run_case(plant, d, cfg, case):
    """One case of ``cfg`` under the design ``d``, rolled out on ``plant``."""
    return jflex.simulate_jit(jflex.experiment(cfg, case, d).replace(plant=plant))


def beam(n, t_final=1.6):
    return jflex.resolve_config(sets=[f"plant.beam={{length = 2.0, EI = 10.0, rho_A = 0.05, n_links = {n}}}",
                                      'lqr.Q="auto"', 'observer.poles="auto"', f"simulation.t_final={t_final}"])


def test_auto_weights_for_two_links_are_the_papers_Q():
    np.testing.assert_array_equal(np.diag(auto_Q(6)), jflex.DEFAULTS["lqr"]["Q"])
    p = auto_poles(41)                                  # 20 links: 2N+1 unmeasured states
    assert p.size == 41 and np.all(p.real < 0)
    np.testing.assert_allclose(np.sort_complex(p), np.sort_complex(np.conj(p)))


def test_five_link_beam_pipeline_runs_with_metrics_for_every_link():
    cfg = beam(5)
    d = jflex.design_from_config(cfg)
    plant, model = d.plant, jflex.linearize_jit(d.plant)
    assert plant.n_links == 5 and d.K.shape == (12,)
    wn, zeta = jflex.closed_loop_modes(d, None, model)
    assert np.all(np.linalg.eigvals(np.asarray(model.A - model.B @ d.K[None, :])).real < 0)
    m, _ = run_case(plant, d, cfg, "two_mode")
    cells = jflex.table4(m)
    assert [k for k in cells if k.startswith("theta")] == [f"theta{i}_max_deg" for i in range(1, 6)]
    assert [k for k in cells if k.startswith("dtheta")] == [f"dtheta{i}_max" for i in range(1, 6)]
    assert not bool(m.diverged) and all(np.isfinite(v) for v in cells.values())
    assert 0.5 < cells["x_max"] < 1.1                     # the cart is on its way to 1 m


def test_three_link_sweep_equals_individual_rollouts():
    cfg = beam(3)
    d = jflex.design_from_config(cfg)
    plant = d.plant
    varies = _sweep.parse_varies(["plant.joint_stiffness[2]=-20%:+20%"], plant)
    vals = np.array([[float(plant.joint_stiffness[2]) * 0.8], [float(plant.joint_stiffness[2]) * 1.2]])
    metrics, _ = _sweep.run(_sweep.setup(cfg, varies, "two_mode", chunk=2), vals, progress=False)
    for i, k in enumerate(vals[:, 0]):
        p = plant._replace(joint_stiffness=plant.joint_stiffness.at[2].set(k))
        ref = jflex.table4(run_case(p, d, cfg, "two_mode")[0])
        for key, v in ref.items():
            assert metrics[key][i] == pytest.approx(v, rel=1e-10, abs=1e-13)


PAPER_POLE = "plant.beam={length = 2.0, EI = 500.0, rho_A = 0.05, n_links = %d, base_stiffness = 5.0}"


def test_paper_pole_as_a_two_link_beam_is_the_papers_model(paper):
    cfg0, plant0, model0, d0 = paper
    cfg = jflex.resolve_config(sets=[PAPER_POLE % 2])
    d = jflex.design_from_config(cfg)
    plant = d.plant
    assert jax.tree.structure(plant) == jax.tree.structure(plant0)    # the same terms absent (no damping)
    for a, b in zip(jax.tree.leaves(plant), jax.tree.leaves(plant0)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-15)
    np.testing.assert_allclose(d.K, d0.K, rtol=1e-12)
    np.testing.assert_allclose(d.observer.L, d0.observer.L, rtol=1e-12)
    short = [PAPER_POLE % 2, "simulation.t_final=1.6"]
    m = jflex.table4(run_case(plant, d, jflex.resolve_config(sets=short), "two_mode")[0])
    m0 = jflex.table4(run_case(plant0, d0, jflex.resolve_config(sets=["simulation.t_final=1.6"]), "two_mode")[0])
    assert m == pytest.approx(m0, rel=1e-12)


def test_paper_controller_runs_on_a_four_link_pole(paper):
    cfg0, _, model0, d0 = paper
    cfg = jflex.resolve_config(sets=[PAPER_POLE % 4, "simulation.t_final=1.6"], designs=False)
    plant4 = jflex.plant_from_config(cfg)
    import jax.numpy as jnp

    ref, _ = jflex.case_inputs(d0, "two_mode", cfg0["simulation"]["move"], model0)
    m, _ = jflex.rollout_jit(plant4, d0, jflex.padded(ref), jflex.options_from_config(cfg["simulation"], 4), t_final=1.6, dt=1e-3,
                             observer=jnp.asarray(True))
    cells = jflex.table4(m)
    assert not bool(m.diverged) and "theta4_max_deg" in cells
    # the two-link model is a good model of this pole at the move's time scale (README study)
    m2 = jflex.table4(run_case(paper[1], paper[3], jflex.resolve_config(sets=["simulation.t_final=1.6"]), "two_mode")[0])
    assert cells["theta1_max_deg"] == pytest.approx(m2["theta1_max_deg"], rel=0.05)
    with pytest.raises(ValueError, match="full-state feedback"):
        jflex.rollout(plant4, d0, jflex.padded(ref), jflex.options_from_config(cfg["simulation"], 4), t_final=1.6, dt=1e-3, observer=False)
