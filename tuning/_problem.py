"""A tuning problem from a resolved config: the nominal design inputs, the plants the objective
is evaluated on (one, or a seeded batch of perturbed plants), and the loss of the parameters."""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import jflex

from ._chain import compensation_of, design_chain, initial_params
from ._fit_keys import FitKey, plant_at
from ._objective import aggregate, settle_objective
from ._shaper import initial_shaper, shaper_params
from ._spec import TuningSpec, tuning_spec


class Problem(NamedTuple):
    """``experiment`` the nominal closed loop of the tuned case over the tuning horizon (its
    design is replaced by each iterate's), ``model`` its plant's linear model, ``q_diag``, ``r``
    and ``poles`` the config's weights and observer poles, ``plants`` the perturbed batch
    (robust tuning) or None, ``n_modes`` the shaped modes, ``shaper0`` the start of the tuned
    shaper (None when the shaper follows the modes), ``integral`` the config's integral weight
    (None: no integral action) and ``integral_band`` its gate; the experiment holds the config's friction compensation."""

    cfg: jflex.Config
    spec: TuningSpec
    experiment: jflex.Experiment
    model: jflex.LinearModel
    q_diag: np.ndarray
    r: float
    poles: np.ndarray
    plants: jflex.Plant | None
    n_modes: int
    shaper0: jflex.Shaper | None = None
    integral: float | None = None
    integral_band: float | None = None

    @property
    def plant(self) -> jflex.Plant:
        return self.experiment.plant


def diagonal_weights(d: jflex.Design) -> tuple[np.ndarray, float]:
    """The diagonal of Q and the scalar R of a design (refused if Q is a full matrix)."""
    Q = np.asarray(d.Q)
    if not np.allclose(Q, np.diag(np.diag(Q)), rtol=0, atol=0):
        raise ValueError("lqr.Q is a full matrix: tuning works on a diagonal Q (give lqr.Q as a list)")
    return np.diag(Q).copy(), float(np.asarray(d.R)[0, 0])


def perturbed_plants(plant: jflex.Plant, samples: int, stiffness_error: float, mass_error: float, seed: int,
                     vertices: bool = False):
    """``samples`` plants with every joint stiffness and link mass scaled by an independent
    uniform factor in ``[1 − e, 1 + e]`` (seeded; a batched `Plant`), followed with
    ``vertices`` by the 2^(2n) plants at the corners of that box."""
    ks, km = jax.random.split(jax.random.PRNGKey(seed))
    n = plant.n_links
    fk = jax.random.uniform(ks, (samples, n), minval=1 - stiffness_error, maxval=1 + stiffness_error)
    fm = jax.random.uniform(km, (samples, n), minval=1 - mass_error, maxval=1 + mass_error)
    if vertices:
        signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * (2 * n), indexing="ij")).reshape(2 * n, -1).T
        fk = jnp.concatenate([fk, 1 + stiffness_error * signs[:, :n]])
        fm = jnp.concatenate([fm, 1 + mass_error * signs[:, n:]])
    return jax.vmap(lambda a, b: plant._replace(joint_stiffness=plant.joint_stiffness * a,
                                                link_masses=plant.link_masses * b))(fk, fm)


def with_coulomb_spread(plants: jflex.Plant, error: float, seed: int) -> jflex.Plant:
    """The batch ``plants`` with each cart's Coulomb force scaled by a uniform factor in
    ``[1 − error, 1 + error]`` (seeded apart from the batch's own draw); none to scale, none scaled."""
    if plants.cart_coulomb is None:
        return plants
    n = plants.joint_stiffness.shape[0]
    f = jax.random.uniform(jax.random.fold_in(jax.random.PRNGKey(seed), 7), (n,), minval=1 - error, maxval=1 + error)
    coulomb = jnp.broadcast_to(plants.cart_coulomb, (n,)) * f
    return plants._replace(cart_coulomb=coulomb)


def identified_plants(plant: jflex.Plant, dist, samples: int, seed: int):
    """``samples`` plants with the identified values drawn from their Gaussian (in their
    logarithms, seeded; a batched `Plant`), every other value nominal."""
    values = jnp.asarray(jflex.draw_identified(dist, samples, seed))
    keys = [FitKey(k, f, i, 1.0) for k, f, i in zip(dist.keys, dist.fields, dist.indices)]
    return jax.vmap(lambda v: plant_at(plant, keys, v))(values)


def make_problem(cfg: jflex.Config | dict, seed: int | None = None, t_final: float | None = None) -> Problem:
    """Validate ``cfg`` (``[tuning]`` included) and build the `Problem`; ``seed`` overrides
    ``tuning.seed`` (the robust batch's draw), ``t_final`` the tuning horizon (s; a grown one)."""
    cfg = jflex.as_config(cfg)
    spec = tuning_spec(cfg)
    if seed is not None:
        spec = spec._replace(seed=int(seed))
    if t_final is not None:
        spec = spec._replace(t_final=float(t_final))
    exp = jflex.experiment(cfg, spec.case, t_final=spec.t_final)
    d = exp.design
    q, r = diagonal_weights(d)
    poles = jflex.observer_poles(cfg, 2 * d.plant.n_dof - 1)
    rb = spec.robust
    plants = None
    if rb.mode != "none":
        plants = (identified_plants(exp.plant, rb.identified, rb.samples, spec.seed) if rb.distribution == "identified"
                  else perturbed_plants(exp.plant, rb.samples, rb.stiffness_error, rb.mass_error, spec.seed,
                                        rb.vertices))
        if rb.coulomb_error:
            plants = with_coulomb_spread(plants, rb.coulomb_error, spec.seed)
    opts = exp.options._replace(soft_rate=jnp.asarray(spec.soft_rate), soft_width=jnp.asarray(spec.soft_width))
    # the observer as a python bool: the tuning program holds one kind of feedback
    exp = exp.replace(options=opts, observer=bool(exp.observer))
    model = jflex.linearize_jit(d.plant)
    n_modes = jflex.CASES[spec.case]
    shaper0 = None
    if "shaper" in spec.tune:
        sh = spec.shaper
        shaper0 = initial_shaper(sh.init, d, n_modes, sh.impulses, sh.max_duration, model, cfg)
        shaper_params(shaper0, sh.max_duration)   # refuses a start longer than the bound
    return Problem(cfg, spec, exp, model, q, r, poles, plants, n_modes, shaper0, jflex.integral_weight(cfg),
                   jflex.integral_band(cfg))


def start_params(problem: Problem) -> dict:
    """The parameters of the start: the config's weights (and the start shaper, if tuned)."""
    s = problem.spec
    comp = problem.experiment.compensation
    params = initial_params(problem.q_diag, problem.r, s.tune, s.zero_floor, problem.integral,
                            None if comp is None else float(comp.gain))
    if problem.shaper0 is not None:
        params.update(shaper_params(problem.shaper0, s.shaper.max_duration))
    return params


Objective = Callable[[jflex.Metrics], jnp.ndarray]


def make_loss(problem: Problem, objective: Objective | None = None, t_final: float | None = None):
    """``loss(params) -> (value, metrics)``: the chain, the rollout(s) and the objective.

    ``objective`` maps one rollout's `jflex.Metrics` to a scalar (default: `settle_objective`
    with the spec's bounds); over a robust batch it is aggregated by ``tuning.robust.mode``.
    Pure and traceable: wrap it in ``jax.value_and_grad(..., has_aux=True)`` and ``jit``.
    """
    spec = problem.spec
    obj = objective or (lambda m: settle_objective(m, spec))
    exp = problem.experiment if t_final is None else problem.experiment.replace(t_final=float(t_final))
    move = float(exp.reference.move)

    def loss(params):
        d, ref = design_chain(params, exp.design.plant, problem.model, problem.q_diag, problem.r,
                              problem.poles, problem.n_modes, move, spec.shaper.max_duration, problem.integral,
                              problem.integral_band)
        tuned = exp.replace(design=d, reference=ref, compensation=compensation_of(params, exp.compensation))
        if problem.plants is None:
            m = jflex.simulate(tuned)[0]
            return obj(m), m
        m = jax.vmap(lambda p: jflex.simulate(tuned.replace(plant=p))[0])(problem.plants)
        rb = spec.robust
        return aggregate(jax.vmap(obj)(m), rb.mode, rb.worst_temperature), m

    return loss
