"""`tune_lqr`: gradient descent (optax) on the LQR weights through the whole chain and rollout."""

from __future__ import annotations

import time
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

import jflex

from . import _checkpoint
from ._chain import weights
from ._problem import Objective, Problem, make_loss, make_problem, start_params
from ._shaper import merged, params_shaper
from ._spec import TuningSpec

HISTORY = ("objective", "t_s", "t_s_soft", "u_max")


class TuneState(NamedTuple):
    """The optimiser's carry: the ``params`` and ``opt_state``, the ``best`` feasible params so
    far with their objective ``best_value`` and ``best_step`` (−1: none yet), the ``step``."""

    params: dict
    opt_state: object
    best: dict
    best_value: jnp.ndarray
    best_step: jnp.ndarray
    step: jnp.ndarray


class TuneResult(NamedTuple):
    """What `tune_lqr` found. ``config`` is the input config with the tuned ``lqr`` (and
    ``observer``) values: `jflex.design_from_config` of it replays the design. ``before`` /
    ``after`` are `jflex.summary` dicts of ordinary rollouts (``simulation.t_final``) of the
    tuned case; ``best_step`` the step whose parameters were kept (−1: none feasible, the
    start); ``robust_before`` / ``robust_after`` the worst case and mean over the robust
    batch (``None`` without one). ``traces`` counts compilations of the step (1 = none per step).
    ``design`` is the tuned config's `jflex.Design` (None when the result was not evaluated);
    ``shaper`` the tuned loop's shaper (``amplitudes``, ``times`` sorted, ``duration``): the
    tuned one, or the modes' shaper of the tuned design. ``stopped`` is ``(k, what)`` when the
    run stopped at step ``k`` (0: the start) because its ``what`` (``"objective"`` or
    ``"gradient"``) was not finite, None when it ran every step. ``horizon`` is the tuning
    rollouts' horizon (s); ``grown`` is ``(t_s, horizon)`` when the start settled only at
    ``t_s`` ≥ ``tuning.t_final`` and the horizon grew (``tuning.horizon = "grow"``), else None.
    """

    config: dict
    params: dict
    history: dict
    before: dict
    after: dict
    robust_before: dict | None
    robust_after: dict | None
    steps: int
    best_step: int
    traces: int
    wall_s: float
    design: jflex.Design | None = None
    shaper: dict | None = None
    stopped: tuple[int, str] | None = None
    horizon: float | None = None
    grown: tuple[float, float] | None = None


def _all_finite(*trees) -> jnp.ndarray:
    """Whether every leaf of ``trees`` is finite (a traced bool)."""
    return jnp.all(jnp.asarray([jnp.all(jnp.isfinite(v)) for t in trees for v in jax.tree_util.tree_leaves(t)]))


def make_optimizer(spec: TuningSpec, steps: int) -> optax.GradientTransformation:
    """The ``[tuning]`` optimiser; a cosine schedule decays the rate to 10% over the steps
    after ``warmup`` steps of a linear rise from 0."""
    w = min(spec.warmup, steps)
    lr = (optax.cosine_decay_schedule(spec.learning_rate, max(steps - w, 1), alpha=0.1)
          if spec.schedule == "cosine" else optax.constant_schedule(spec.learning_rate))
    if w:
        lr = optax.join_schedules([optax.linear_schedule(0.0, spec.learning_rate, w), lr], [w])
    return {"adam": optax.adam, "sgd": optax.sgd}[spec.optimizer](lr)


def feasible(m: jflex.Metrics, spec: TuningSpec):
    """Every rollout (of a batch) within the bounds on |u| and |θ_i| and not diverged."""
    return (jnp.all(m.u_max <= spec.u_max) & jnp.all(m.q_max[..., 1:] <= jnp.deg2rad(spec.theta_max_deg))
            & ~jnp.any(m.diverged))


def _moved(params: dict, start: dict, key: str) -> np.ndarray:
    """Which entries of ``params[key]`` differ from the start's (none when ``key`` is not tuned)."""
    if key not in params:
        return np.zeros((), bool)
    return np.asarray(params[key]) != np.asarray(start[key])


def tuned_config(problem: Problem, params: dict) -> jflex.Config:
    """The config with the tuned weights written back (numbers a TOML file can hold). An entry
    the tuner did not move keeps the config's own value: a zero of Q stays zero (not its start
    at ``tuning.zero_floor``), and the start (no step kept) gives the config back exactly."""
    q, r, poles = weights(params, problem.q_diag, problem.r, problem.poles)
    start = start_params(problem)
    lqr, changes = {}, {}
    if _moved(params, start, "log_integral").any():
        lqr["integral"] = float(np.exp(params["log_integral"]))
    if _moved(params, start, "log_compensation").any():
        changes["controller"] = {"compensation_gain": float(np.exp(params["log_compensation"]))}
    moved_q = _moved(params, start, "log_q")
    if moved_q.any():
        lqr["Q"] = [float(v) for v in np.where(moved_q, np.asarray(q), problem.q_diag)]
    if _moved(params, start, "log_r").any():
        lqr["R"] = float(r)
    if _moved(params, start, "log_observer").any():
        changes["observer"] = {"poles": [_pole_text(complex(p)) for p in np.asarray(poles)]}
    if "shaper_logits" in params:
        sh = params_shaper(params, problem.spec.shaper.max_duration)
        changes["shaper"] = {"amplitudes": [float(v) for v in np.asarray(sh.amplitudes)],
                             "times": [float(v) for v in np.asarray(sh.times)]}
    if lqr:
        changes["lqr"] = lqr
    # (not validated again: the tuner's values are the checked start's, moved in their logarithms)
    return jflex.config_with(problem.cfg, changes, validate=False)


def tuned_case(problem: Problem) -> str:
    """The case that replays the tuned loop: ``tuned`` (the config's ``[shaper]``) when the
    shaper was tuned, else the tuned case of ``[tuning]``."""
    return jflex.TUNED if problem.shaper0 is not None else problem.spec.case


def shaper_record(shaper: jflex.Shaper) -> dict:
    """``{"amplitudes", "times", "duration"}`` of a shaper, sorted by time (coincident merged)."""
    A, t = merged(shaper)
    return {"amplitudes": A.tolist(), "times": t.tolist(), "duration": float(t[-1])}


def _pole_text(p: complex) -> str:
    if abs(p.imag) < 1e-300:
        return repr(p.real)
    return f"{p.real!r}{'+' if p.imag >= 0 else '-'}{abs(p.imag)!r}j"


def evaluate(cfg: jflex.Config, case: str, plants=None, design: jflex.Design | None = None) -> tuple[dict, dict | None]:
    """Ordinary rollouts of a config's design (``design``, default designed from ``cfg``):
    ``(summary, robust)``; ``robust`` holds the worst case and mean of the batch ``plants`` (the
    nominal design on each) when given."""
    exp = jflex.experiment(cfg, case, design)
    nominal = jflex.summary(jflex.simulate_jit(exp)[0])
    if plants is None:
        return nominal, None
    mb, _ = jax.vmap(lambda p: jflex.simulate_jit(exp.replace(plant=p)))(plants)
    rows = [jflex.summary(jax.tree_util.tree_map(lambda v, i=i: v[i], mb)) for i in range(int(mb.u_max.shape[0]))]
    keys = [k for k, v in rows[0].items() if isinstance(v, float)]
    robust = {"samples": len(rows), "diverged": sum(r["diverged"] for r in rows),
              "unsettled": sum(not r["settled"] for r in rows),
              "worst": {k: max(r[k] for r in rows) for k in keys},
              "mean": {k: float(np.mean([r[k] for r in rows])) for k in keys}}
    return nominal, robust


class Tuner:
    """A tuning run's problem and its compiled step, reusable across `run` calls (a notebook
    can run, inspect, and resume without compiling again). `tune_lqr` is ``Tuner(...).run()``.

    **Arguments:** ``cfg`` a resolved config (default: the paper's, `jflex.resolve_config`);
    ``steps`` (default ``tuning.steps``); ``seed`` (default ``tuning.seed``: the robust batch);
    ``objective`` a function of one rollout's `jflex.Metrics` to a scalar to minimise (default
    `settle_objective`); ``optimizer`` an optax transformation (default from ``[tuning]``).
    """

    def __init__(self, cfg: jflex.Config | dict | None = None, *, steps: int | None = None, seed: int | None = None,
                 objective: Objective | None = None, optimizer: optax.GradientTransformation | None = None):
        self.cfg = jflex.resolve_config() if cfg is None else jflex.as_config(cfg)
        self.problem = make_problem(self.cfg, seed)
        spec = self.problem.spec
        self.steps = spec.steps if steps is None else int(steps)
        if self.steps < 0:
            raise ValueError(f"steps = {self.steps} is invalid: expected a non-negative integer")
        self.optimizer = optimizer or make_optimizer(spec, self.steps)
        # the start's values (an init file's contents, not its name) and the build and devices
        start = [np.asarray(v).tolist() for v in jax.tree_util.tree_leaves(start_params(self.problem))]
        ident = spec.robust.identified      # the identified distribution's values, not its file's name
        drawn = None if ident is None else [ident.keys, ident.mean.tolist(), ident.cov.tolist()]
        chosen = spec.optimizer if optimizer is None else "custom"
        self.fingerprint = jflex.internal.fingerprint(self.problem.cfg, spec.seed, chosen, self.steps, start, drawn,
                                                      jflex.internal.run_identity())
        self.traces = 0
        self.objective = objective
        self.grown = None
        self._compile()

    def _compile(self) -> None:
        """The jitted optimiser step of the problem (compiled at its first call)."""
        loss = make_loss(self.problem, self.objective)
        opt, spec = self.optimizer, self.problem.spec

        def update(state: TuneState):
            self.traces += 1  # runs only while tracing: counts compilations
            (value, m), grad = jax.value_and_grad(loss, has_aux=True)(state.params)
            upd, opt_state = opt.update(grad, state.opt_state, state.params)
            better = feasible(m, spec) & (value < state.best_value)
            best = jax.tree_util.tree_map(lambda a, b: jnp.where(better, a, b), state.params, state.best)
            state = TuneState(optax.apply_updates(state.params, upd), opt_state, best,
                              jnp.where(better, value, state.best_value), jnp.where(better, state.step, state.best_step),
                              state.step + 1)
            return state, value, m, _all_finite(grad, state.params)

        self._update = jax.jit(update)

    def _grow_horizon(self, before: dict, robust: dict | None) -> None:
        """``tuning.horizon = "grow"``: a start whose (worst) settling time in ordinary rollouts is
        at or past the tuning horizon, where the smooth settling time saturates and its gradient
        vanishes, gets the horizon ``1.5 t_s`` (whole steps, at most ``simulation.t_final``)."""
        spec = self.problem.spec
        t_s = max(before["t_s"], robust["worst"]["t_s"] if robust else 0.0)
        if spec.horizon != "grow" or t_s < spec.t_final or self.grown is not None:
            return
        dt, t_max = float(self.cfg.simulation.dt), float(self.cfg.simulation.t_final)
        horizon = min(t_max, dt * np.ceil(1.5 * t_s / dt - 1e-9))
        if horizon <= spec.t_final:
            return
        self.problem = make_problem(self.cfg, spec.seed, t_final=horizon)
        self.grown = (float(t_s), float(horizon))
        self._compile()

    def initial_state(self):
        params = start_params(self.problem)
        # explicit dtypes (no weak types), so the state after a step has the same types: one trace
        return TuneState(params, self.optimizer.init(params), params, jnp.full((), jnp.inf, jnp.float64),
                         jnp.full((), -1, jnp.int32), jnp.zeros((), jnp.int32))

    def _steps(self, checkpoint, resume: bool, progress: bool, callback):
        """The optimisation loop: ``(state, history, stop)`` after ``steps`` steps (from the
        checkpoint with ``resume``); ``stop`` is None, or ``(k, what)`` when step ``k``'s
        objective or gradient (``what``) is not finite: the loop stops there, that step
        discarded (neither recorded nor saved). Ctrl-C raises ``KeyboardInterrupt`` saying where
        it stopped."""
        state = self.initial_state()
        history = {k: [] for k in HISTORY}
        start = 0
        if resume:
            loaded = _checkpoint.load(checkpoint, state, self.fingerprint)
            if loaded is not None:
                start, state, history = loaded
        bar = jflex.internal.progress(self.steps, "tune", "step", progress, initial=start)
        k, stop = start, None
        try:
            for k in range(start, self.steps):
                new, value, m, finite = self._update(state)
                if not bool(finite):
                    stop = (k, "objective" if not np.isfinite(float(value)) else "gradient")
                    break
                state = new
                rec = {"objective": float(value), "t_s": float(jnp.max(m.t_settle)),
                       "t_s_soft": float(jnp.max(m.t_settle_soft)), "u_max": float(jnp.max(m.u_max))}
                for key in HISTORY:
                    history[key].append(rec[key])
                if checkpoint is not None:
                    _checkpoint.save(checkpoint, k + 1, state, history, self.fingerprint)
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(objective=f"{rec['objective']:.4f}", t_s=f"{rec['t_s']:.3f}", u=f"{rec['u_max']:.2f}")
                if callback is not None:
                    callback(k, rec)
        except KeyboardInterrupt as e:
            raise jflex.internal.interrupted("step", k, self.steps, checkpoint, "run", e) from None
        finally:
            if bar is not None:
                bar.close()
        return state, history, stop

    def run(self, checkpoint=None, resume: bool = False, progress: bool = True,
            callback: Callable[[int, dict], None] | None = None, evaluate_result: bool = True) -> TuneResult:
        """Run to ``steps`` (from the checkpoint with ``resume``), saving after every step to
        ``checkpoint``; ``callback(step, record)`` after each. An interruption (an exception,
        Ctrl-C) leaves the last completed step in the checkpoint.

        The result is the best *feasible* iterate (objective lowest among the steps whose
        rollouts keep within ``tuning.u_max`` and ``tuning.theta_max_deg``; the start if none
        is), since the penalties let the last iterate hover around a bound. Deterministic: the
        same config and seed give the same result, interrupted and resumed or not. A step whose
        objective or gradient is not finite (a learning rate too large) stops the run there
        (``stopped``), keeping the best of the steps before it.
        """
        t0 = time.perf_counter()
        if resume and checkpoint is None:
            raise ValueError("resume needs a checkpoint folder (the folder of the interrupted run)")
        before = rb = None
        if evaluate_result or self.problem.spec.horizon == "grow":     # the start, in ordinary rollouts
            before, rb = evaluate(self.cfg, self.problem.spec.case, self.problem.plants,
                                  self.problem.experiment.design)
            self._grow_horizon(before, rb)
        if checkpoint is None:
            state, history, stop = self._steps(None, False, progress, callback)
        else:
            with jflex.internal.folder_lock(checkpoint, "tuning run", claim=True):    # not a sweep's folder
                if not resume and _checkpoint.exists(checkpoint):
                    raise ValueError(f"'{checkpoint}' already holds a tuning checkpoint: resume it "
                                     f"(--resume), or choose an empty folder")
                state, history, stop = self._steps(checkpoint, resume, progress, callback)
        problem, spec = self.problem, self.problem.spec
        found = int(state.best_step) >= 0
        params, best_step = (state.best, int(state.best_step)) if found else (start_params(problem), -1)
        tuned = tuned_config(problem, params)
        after = ra = design = shaper = None
        if evaluate_result:
            design = jflex.design_from_config(tuned)      # the design that the written config replays
            after, ra = evaluate(tuned, tuned_case(problem), problem.plants, design)
            shaper = shaper_record(jflex.experiment(tuned, tuned_case(problem), design).reference.shaper)
        if not evaluate_result:
            before = rb = None
        return TuneResult(tuned, jax.tree_util.tree_map(np.asarray, params), history, before, after,
                          rb, ra, self.steps, best_step, self.traces, time.perf_counter() - t0, design, shaper,
                          stop, spec.t_final, self.grown)


def tune_lqr(cfg: jflex.Config | dict | None = None, *, steps: int | None = None, seed: int | None = None,
             objective: Objective | None = None, optimizer: optax.GradientTransformation | None = None,
             checkpoint=None, resume: bool = False, progress: bool = True,
             callback: Callable[[int, dict], None] | None = None) -> TuneResult:
    """Tune the diagonal of Q and R (``tuning.tune``) by gradient through design and rollout:
    ``Tuner(cfg, steps=, seed=, objective=, optimizer=).run(checkpoint, resume, progress,
    callback)`` (see `Tuner`)."""
    return Tuner(cfg, steps=steps, seed=seed, objective=objective, optimizer=optimizer).run(
        checkpoint, resume, progress, callback)
