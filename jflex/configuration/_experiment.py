"""The config's way in: a resolved config is parsed once into a `Design` and an `Experiment`,
and `simulate(experiment)` is the one rollout that ``reproduce``, ``sweep``, ``tune`` and the
tuning loss run."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ._cases import Case, case_inputs, parse_case
from ..simulation._compensation import Compensation
from ._controller_section import compensation_from_config, sampling_from_config
from ._config import integral_band, integral_weight, lqr_Q, observer_poles, plant_from_config, weight_matrix
from ..synthesis._design import Design, design, integral_plant, integral_weights
from ..synthesis._discrete_design import shaping_modes
from ..plant._linear import check_stabilisable, linearize_jit
from ..synthesis._lqr import lqr, riccati_accepted
from ..simulation._options import SimOptions
from ._simulation_section import options_from_config
from ..synthesis._place import check_placement
from ..plant._plant import Plant
from ..simulation._reference import Reference
from ..simulation._rollout import rollout, rollout_jit
from ..synthesis._sampling import Sampling
from ._sections import Config, as_config, raw_of

_design_jit = jax.jit(design)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Experiment:
    """One closed-loop run, everything a rollout needs (a pytree: vmap over any leaf).

    ``plant`` the true plant, ``design`` the controller (designed on ``design.plant``),
    ``reference`` the shaped command, ``options`` the real-world options, ``observer`` whether
    the reduced-order observer runs (an array, so both kinds of feedback share a compilation);
    ``t_final`` and ``dt`` (s, static) the horizon and the step; ``sampling`` the digital
    controller (`jflex.Sampling`), None for the continuous one; ``compensation`` the
    controller's friction compensation (`jflex.Compensation`), None for none.
    """

    plant: Plant
    design: Design
    reference: Reference
    options: SimOptions
    observer: jnp.ndarray
    t_final: float = dataclasses.field(metadata=dict(static=True))
    dt: float = dataclasses.field(metadata=dict(static=True))
    sampling: Sampling | None = None
    compensation: Compensation | None = None

    def replace(self, **changes) -> "Experiment":
        return dataclasses.replace(self, **changes)


def design_from_config(cfg: Config | dict) -> Design:
    """Validate a resolved config's plant, weights and poles and design on its plant."""
    plant = plant_from_config(cfg)
    n = 2 * plant.n_dof
    Q = lqr_Q(cfg, n)
    R = weight_matrix(raw_of(cfg)["lqr"]["R"], 1, "lqr.R", definite=True)
    W = integral_weight(cfg)
    poles = observer_poles(cfg, n - 1)
    model = linearize_jit(plant)
    check_stabilisable(model.A, model.B, "the plant (A, B)")
    d = _design_jit(plant, Q, R, jnp.asarray(poles), model, W, integral_band(cfg))
    A, B, Qa = (model.A, model.B, Q) if W is None else (*integral_plant(model.A, model.B), integral_weights(Q, W))
    if not riccati_accepted(A, B, Qa, R, d.S):     # the jitted solver's result failed: the checked path
        K, S, _ = lqr(A, B, Qa, R)                 # (Newton polish, Schur) or LqrError
        d = d._replace(K=K[0, :n], S=S, Ki=None if W is None else K[0, n])
    A = np.asarray(model.A)
    if W is not None and not abs(float(d.K[0])) > 0:
        raise ValueError("lqr.integral: the design's gain on the cart position is 0, so the reference cannot "
                         "enter the integral (ξ̇ = x − u_s / K₀); weight the cart position in lqr.Q")
    try:        # the observer's error poles are the eigenvalues of F = A22 − L A12
        check_placement(A[1:, 1:].T, A[0:1, 1:].T, np.asarray(d.observer.L)[None, :], poles)
    except ValueError as e:
        raise ValueError(f"observer.poles: {e}") from None
    return d


def experiment(cfg: Config | dict, case: str | Case, design: Design | None = None, *,
               t_final: float | None = None) -> Experiment:
    """The `Experiment` of a resolved config and a case (a `jflex.CASES` name, ``tuned`` for the
    config's ``[shaper]``, or a shaper file):
    the config's plant under ``design`` (default: designed from the config) with the config's
    friction compensation (its beliefs from the design's plant), over
    ``simulation.t_final`` or the given ``t_final`` (s)."""
    cfg = as_config(cfg)
    d = design_from_config(cfg) if design is None else design
    sim = cfg.simulation
    plant = d.plant if design is None else plant_from_config(cfg)   # designed on the config's plant
    samp = sampling_from_config(cfg)
    ref, observer = case_inputs(d, parse_case(case, cfg), sim.move, linearize_jit(d.plant),
                                shaping_modes(d, samp) if samp is not None and samp.design == "discrete" else None)
    if not observer and d.K.shape[0] != 2 * plant.n_dof:
        raise ValueError("the unshaped case is full-state feedback and needs a design of the plant's own size")
    return Experiment(plant, d, ref, options_from_config(sim, plant.n_links), jnp.asarray(observer),
                      float(sim.t_final if t_final is None else t_final), float(sim.dt), samp,
                      compensation_from_config(cfg, d.plant))


def simulate(exp: Experiment, save_every: int = 0):
    """`jflex.rollout` of an `Experiment`: ``(Metrics, Trajectory | None)``."""
    return rollout(exp.plant, exp.design, exp.reference, exp.options, t_final=exp.t_final, dt=exp.dt,
                   observer=exp.observer, save_every=save_every, sampling=exp.sampling,
                   compensation=exp.compensation)


def simulate_jit(exp: Experiment, save_every: int = 0):
    """`simulate` compiled: `jflex.rollout_jit` of the experiment (one compilation cache for
    both; ``t_final``, ``dt`` and ``save_every`` static, everything else traced)."""
    # save_every only when saving, sampling only when sampled: jit keys its cache on the keywords
    # given, so a call that leaves them out and one through here then share one compilation
    extra = {"save_every": save_every} if save_every else {}
    if exp.sampling is not None:
        extra["sampling"] = exp.sampling
    if exp.compensation is not None:
        extra["compensation"] = exp.compensation
    return rollout_jit(exp.plant, exp.design, exp.reference, exp.options, t_final=exp.t_final, dt=exp.dt,
                       observer=exp.observer, **extra)
