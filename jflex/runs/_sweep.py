"""Robustness sweeps: plants drawn over ranges of plant keys, rolled out in chunks, sharded.

The controller is designed once on the nominal config (or, with ``redesign``, for every sampled
plant by a vectorised Riccati solve). Samples run in fixed-size chunks — one compilation, memory
bounded by the chunk — each chunk's batch sharded over every device JAX sees, and each finished
chunk written atomically to the checkpoint folder so that an interrupted sweep resumes from its
completed chunks without losing or repeating a sample.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import re
import time
from pathlib import Path
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ..configuration._cases import Case, padded, parse_case
from ..io._checkpoint_files import fingerprint, folder_lock, interrupted, load_checked, run_identity, save_checked
from ..configuration._config import observer_poles
from ..configuration._sections import Config, as_config
from ..synthesis._design import design, mode_shaper
from ._distributed import is_main_process
from ..configuration._experiment import Experiment, experiment, simulate, simulate_jit
from ..plant._linear import linearize
from ..simulation._metrics import metric_arrays, metric_names
from ..plant._plant import Plant, make_plant, with_terms
from ..io._progress import progress as progress_bar
from ..simulation._sampled_rollout import m_delay, m_period
from ..synthesis._sampling import CONTROLLER_KEYS, Sampling, check_controller, sampled_loop_radius

ARRAY_KEYS = ("link_masses", "link_lengths", "joint_stiffness", "joint_damping")
SCALAR_KEYS = ("cart_mass", "gravity", "cart_friction", "cart_coulomb", "coulomb_velocity", "cart_stiction",
               "stribeck_velocity")
_POSITIVE = ("cart_mass", "link_masses", "link_lengths", "coulomb_velocity", "stribeck_velocity")
_VARY = re.compile(r"^plant\.([a-z_]+)(?:\[(-?\d+)\])?=([^:]+):([^:]+)$")
_VARY_CONTROLLER = re.compile(r"^controller\.([a-z_]+)=([^:]+):([^:]+)$")
# the controller's instants, drawn on the integration grid (whole steps of simulation.dt)
ON_GRID = ("controller.sample_period", "controller.delay")


class Vary(NamedTuple):
    """One varied value: ``key`` as given (``plant.joint_stiffness[1]``), the `Plant` ``field``
    and element ``index`` (None for a scalar) — or the controller's key (``field`` as
    ``controller.sample_period``, a `jflex.Sampling` value) — and the range ``[low, high]``."""

    key: str
    field: str
    index: int | None
    low: float
    high: float


def _bound(text: str, nominal: float, item: str) -> float:
    text = text.strip()
    try:
        if text.endswith("%"):
            return nominal * (1.0 + float(text[:-1]) / 100.0)
        return float(text)
    except ValueError:
        raise ValueError(f"vary '{item}': '{text}' is not a number (or a percentage like -20%)") from None


def parse_vary(item: str, plant: Plant, cfg: Config | None = None) -> Vary:
    """Parse ``plant.KEY[i]=LOW:HIGH`` (absolute values, or ``-20%:+20%`` of the nominal value)
    or ``controller.KEY=LOW:HIGH`` (``cfg``, the resolved config, gives its nominal values)."""
    if item.replace(" ", "").startswith("controller."):
        return _parse_controller_vary(item, cfg)
    m = _VARY.match(item.replace(" ", ""))
    if not m:
        raise ValueError(f"--vary '{item}' is malformed: expected plant.KEY=LOW:HIGH, "
                         f"plant.KEY[i]=LOW:HIGH or controller.KEY=LOW:HIGH, e.g. plant.joint_stiffness[1]=400:600")
    field, idx, lo, hi = m.group(1), m.group(2), m.group(3), m.group(4)
    known = SCALAR_KEYS + ARRAY_KEYS
    if field not in known:
        raise ValueError(f"vary '{item}': unknown plant key '{field}' (one of {', '.join(known)})")
    n = plant.n_links
    if field in ARRAY_KEYS:
        if idx is None:
            raise ValueError(f"vary '{item}': plant.{field} has {n} elements; address one as plant.{field}[0]")
        index = int(idx)
        if not 0 <= index < n:
            raise ValueError(f"vary '{item}': index {index} is out of range for plant.{field} "
                             f"(0 … {n - 1} for {n} links)")
        nominal = float(np.asarray(getattr(with_terms(plant), field))[index])
    else:
        if idx is not None:
            raise ValueError(f"vary '{item}': plant.{field} is a scalar and takes no index")
        index, nominal = None, float(np.asarray(getattr(with_terms(plant), field)))
    low, high = _bound(lo, nominal, item), _bound(hi, nominal, item)
    if not (np.isfinite(low) and np.isfinite(high)):
        raise ValueError(f"vary '{item}': the range must be finite")
    if low > high:
        raise ValueError(f"vary '{item}': LOW = {low:g} is above HIGH = {high:g}")
    if field in _POSITIVE and low <= 0:
        raise ValueError(f"vary '{item}': the range reaches {low:g}, but plant.{field} must stay positive")
    for end in (low, high):     # each end is held to the config's own rules (gravity ≥ 0, …)
        _check_plant_value(plant, field, index, end, item)
    return Vary(item.split("=", 1)[0].strip(), field, index, low, high)


def _parse_controller_vary(item: str, cfg: Config | None) -> Vary:
    """``controller.KEY=LOW:HIGH``: each end held to the rules of ``[controller]``."""
    m = _VARY_CONTROLLER.match(item.replace(" ", ""))
    if not m or cfg is None:
        raise ValueError(f"--vary '{item}' is malformed: expected controller.KEY=LOW:HIGH, "
                         f"e.g. controller.sample_period=0.001:0.01")
    field = m.group(1)
    if field not in CONTROLLER_KEYS:
        raise ValueError(f"vary '{item}': unknown controller key '{field}' (one of {', '.join(CONTROLLER_KEYS)})")
    nominal = float(getattr(as_config(cfg).controller, field))
    low, high = _bound(m.group(2), nominal, item), _bound(m.group(3), nominal, item)
    if not (np.isfinite(low) and np.isfinite(high)):
        raise ValueError(f"vary '{item}': the range must be finite")
    if low > high:
        raise ValueError(f"vary '{item}': LOW = {low:g} is above HIGH = {high:g}")
    if field == "sample_period" and low <= 0:
        raise ValueError(f"vary '{item}': the range reaches {low:g}, but a swept sample period must be positive "
                         f"(the continuous controller is controller.sample_period = 0, a separate sweep)")
    return Vary(item.split("=", 1)[0].strip(), f"controller.{field}", None, low, high)


def _check_controller_ranges(varies: list[Vary], cfg: Config) -> None:
    """Each end of every controller range, rounded to the grid as the draws are, passes
    `check_controller` with the shortest period: a delay within it, a resolution ≥ 0, a period of
    at least one step; a delay or resolution swept needs a sampled controller."""
    ranges = {v.field.split(".", 1)[1]: v for v in varies if v.field.startswith("controller.")}
    if not ranges:
        return
    cfg = as_config(cfg)
    dt = float(cfg.simulation.dt)
    base = {k: float(getattr(cfg.controller, k)) for k in CONTROLLER_KEYS}
    period = ranges["sample_period"].low if "sample_period" in ranges else base["sample_period"]
    period = round(period / dt) * dt
    for key, v in ranges.items():
        if key != "sample_period" and period == 0:
            raise ValueError(f"vary '{v.key}' needs a sampled controller: set controller.sample_period > 0 "
                             f"or vary it as well")
        if key == "sample_period" and v.low < dt * (1 - 1e-9):
            raise ValueError(f"vary '{v.key}={v.low:g}:{v.high:g}': the range reaches {v.low:g} s, below "
                             f"simulation.dt = {dt:g} s (a period needs at least one integration step)")
        t_final = float(cfg.simulation.t_final)
        if v.high > t_final:
            raise ValueError(f"vary '{v.key}={v.low:g}:{v.high:g}': the range reaches {v.high:g} s, beyond "
                             f"simulation.t_final = {t_final:g} s (the controller would never act)")
        for end in (v.low, v.high):
            c = {**base, "sample_period": period}
            c[key] = round(end / dt) * dt if f"controller.{key}" in ON_GRID else end
            try:
                check_controller(c, dt)
            except ValueError as e:
                raise ValueError(f"vary '{v.key}={v.low:g}:{v.high:g}': the range reaches {end:g}, but {e}") from None


def on_grid(varies: list[Vary], values: np.ndarray, dt: float) -> np.ndarray:
    """The values with each controller instant (period, delay) rounded to whole steps of ``dt``,
    as the rollout runs them (the others unchanged)."""
    out = np.array(values, dtype=float)
    for j, v in enumerate(varies):
        if v.field in ON_GRID:
            out[:, j] = np.round(out[:, j] / dt) * dt
    return out


def _check_plant_value(plant: Plant, field: str, index: int | None, value: float, item: str) -> None:
    vals = {f: np.array(getattr(with_terms(plant), f), dtype=float) for f in SCALAR_KEYS + ARRAY_KEYS}
    if index is None:
        vals[field] = np.asarray(value)
    else:
        vals[field][index] = value
    try:
        make_plant(**vals)
    except ValueError as e:
        raise ValueError(f"vary '{item}': the range reaches {value:g}, but {e}") from None


def parse_varies(items, plant: Plant, cfg: Config | None = None) -> list[Vary]:
    """The ``--vary`` items, each parsed and checked (controller keys need the resolved ``cfg``)."""
    if not items:
        raise ValueError("a sweep needs at least one --vary plant.KEY=LOW:HIGH (the plant values it ranges over)")
    varies = [parse_vary(it, plant, cfg) for it in items]
    seen = [v.key for v in varies]
    dup = next((k for k in seen if seen.count(k) > 1), None)
    if dup:
        raise ValueError(f"vary {dup} is given twice")
    if cfg is not None:
        _check_controller_ranges(varies, cfg)
    return varies


def draw(varies: list[Vary], samples: int | None = None, grid: int | None = None, seed: int = 0) -> np.ndarray:
    """``(S, d)`` parameter values: ``samples`` uniform draws (seeded) or a full ``grid`` of
    ``grid`` points per key (``grid^d`` samples, the first key slowest)."""
    lo = np.array([v.low for v in varies])
    hi = np.array([v.high for v in varies])
    if (samples is None) == (grid is None):
        raise ValueError("give exactly one of samples or grid")
    if samples is not None:
        if samples < 1:
            raise ValueError(f"samples = {samples} is invalid: expected a positive integer")
        return lo + np.random.default_rng(seed).random((samples, len(varies))) * (hi - lo)
    if grid < 1:
        raise ValueError(f"grid = {grid} is invalid: expected a positive integer")
    axes = [np.linspace(a, b, grid) if grid > 1 else np.array([0.5 * (a + b)]) for a, b in zip(lo, hi)]
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)


def plants_of(plant: Plant, varies: list[Vary], values) -> Plant:
    """The batched `Plant` of ``values`` (B, d): the nominal plant with the varied entries set."""
    return _plants_at(plant, tuple((v.field, v.index) for v in varies), values)


def _plants_at(plant: Plant, keys, values) -> Plant:
    values = jnp.asarray(values)
    B = values.shape[0]
    if any(getattr(plant, field, 0) is None for field, _ in keys):
        plant = with_terms(plant)       # an absent term that is varied becomes an array
    leaves = {f: jnp.broadcast_to(jnp.asarray(getattr(plant, f)), (B,) + jnp.shape(getattr(plant, f)))
              for f in SCALAR_KEYS + ARRAY_KEYS if getattr(plant, f) is not None}
    for j, (field, index) in enumerate(keys):
        if field.startswith("controller."):
            continue
        leaves[field] = leaves[field].at[:, index].set(values[:, j]) if index is not None else values[:, j]
    return plant._replace(**leaves)


_SAMPLING_FIELDS = {"controller.sample_period": "period", "controller.delay": "delay",
                    "controller.encoder_resolution": "resolution"}


def _samplings_at(sampling: Sampling | None, keys, values) -> Sampling | None:
    """The batched `jflex.Sampling` of ``values`` (None: the continuous controller, nothing varied)."""
    if sampling is None:
        return None
    values = jnp.asarray(values)
    B = values.shape[0]
    leaves = {f: jnp.broadcast_to(getattr(sampling, f), (B,)) for f in ("period", "delay", "resolution")}
    for j, (field, _) in enumerate(keys):
        if field in _SAMPLING_FIELDS:
            leaves[_SAMPLING_FIELDS[field]] = values[:, j]
    return Sampling(**leaves, design=sampling.design)


@functools.partial(jax.jit, static_argnames=("keys", "n_modes", "redesign", "observer"))
def _run_values(exp: Experiment, poles, values, *, keys, n_modes, redesign: bool, observer: bool) -> dict:
    """Metrics of the plants ``values`` (B, d) under ``exp``: ``keys`` the varied (field, index)
    pairs; ``observer`` a python bool, so the program holds one kind of feedback."""
    exp = exp.replace(observer=observer)

    def one(p, s):
        e = exp.replace(sampling=s)
        e = _redesigned(e, p, poles, n_modes) if redesign else e.replace(plant=p)
        out = metric_arrays(simulate(e)[0])
        if s is not None:       # the sampled loop's stability is a result: an unstable one diverges
            lin = linearize(e.plant)
            r = sampled_loop_radius(lin.A, lin.B, e.design, m_period(s, e.dt), m_delay(s, e.dt), observer, s.design)
            out["sampled_radius"] = r
            out["diverged"] = out["diverged"] | ~(r < 1)
        return out

    return jax.vmap(one)(_plants_at(exp.plant, keys, values), _samplings_at(exp.sampling, keys, values))


def sweep_metric_names(exp: Experiment) -> list[str]:
    """The metrics a sweep of ``exp`` gives: `metric_names`, and ``sampled_radius`` (the sampled
    loop's largest eigenvalue modulus, ≥ 1 counted as diverged) for a digital controller."""
    return metric_names(exp.plant.n_links) + (["sampled_radius"] if exp.sampling is not None else [])


class SweepSetup(NamedTuple):
    """A sweep ready to run: the nominal ``experiment``, the ``varies``, the ``case``,
    ``run_chunk`` (values (chunk, d) → dict of (chunk,) arrays), the ``chunk`` size, the
    ``fingerprint`` of everything that determines the result, and ``compile`` (→ ``run_chunk``
    bound to the ahead-of-time compiled executable)."""

    experiment: Experiment
    varies: list
    case: Case
    run_chunk: Callable
    chunk: int
    fingerprint: str
    compile: Callable


def _redesigned(exp: Experiment, p: Plant, poles, n_modes: int) -> Experiment:
    """The experiment on plant ``p`` with the nominal Q, R and observer poles redesigned on it,
    and ZVD shapers on ``p``'s own closed-loop modes (traceable: vmapped over a chunk)."""
    dp = design(p, exp.design.Q, exp.design.R, poles)
    if n_modes == 0:
        return exp.replace(plant=p, design=dp)
    # the nominal step (its move traced: an argument of the sweep's program) on p's own shaper
    ref = padded(dataclasses.replace(exp.reference, shaper=mode_shaper(dp, n_modes)),
                 exp.reference.shaper.amplitudes.shape[0])
    return exp.replace(plant=p, design=dp, reference=ref)


def _swept_sampling(base: Sampling | None, varies: list[Vary], method: str = "emulation") -> Sampling | None:
    """The nominal sampling of a sweep: the config's, or — a continuous config whose sample period
    is swept — one at the range's low end (every sample sets its own)."""
    swept = {v.field: v for v in varies if v.field.startswith("controller.")}
    if base is not None or not swept:
        return base
    if "controller.sample_period" not in swept:
        raise ValueError(f"vary '{next(iter(swept.values())).key}' needs a sampled controller: set "
                         f"controller.sample_period > 0 or vary it as well")
    return Sampling(jnp.asarray(swept["controller.sample_period"].low), jnp.asarray(0.0), jnp.asarray(0.0),
                    design=method)


def setup(cfg: Config, varies: list[Vary], case: str | Case, *, redesign: bool = False, chunk: int = 1024) -> SweepSetup:
    """Design on the nominal config and a compile-ready chunk function (sharded over devices)."""
    case = parse_case(case, cfg)
    if redesign and case.n_modes is None:
        raise ValueError("redesign needs a named case (the shaper follows each plant's modes), not tuned or a shaper file")
    if chunk < 1:
        raise ValueError(f"chunk = {chunk} is invalid: expected a positive integer")
    exp = experiment(cfg, case)
    exp = exp.replace(sampling=_swept_sampling(exp.sampling, varies, as_config(cfg).controller.design))
    poles = jnp.asarray(observer_poles(cfg, 2 * exp.plant.n_dof - 1))
    n_dev = jax.device_count()
    chunk = int(-(-chunk // n_dev) * n_dev)
    batch = NamedSharding(Mesh(np.array(jax.devices()), ("batch",)), PartitionSpec("batch"))
    # the experiment is an argument, not a constant of the program: sweeps of equal shapes (other
    # plants, gains, bounds) share one compilation in a process
    static = dict(keys=tuple((v.field, v.index) for v in varies), n_modes=case.n_modes, redesign=redesign,
                  observer=bool(exp.observer))
    run_values = functools.partial(_run_values, exp, poles, **static)

    def run_chunk(values, fn=run_values):
        values = np.asarray(values, dtype=float)
        out = fn(jax.make_array_from_callback(values.shape, batch, lambda idx: values[idx]))
        if jax.process_count() > 1:  # pragma: no cover - multi-host
            from jax.experimental import multihost_utils

            out = multihost_utils.process_allgather(out, tiled=True)
        return out

    def compile_chunk():
        spec = jax.ShapeDtypeStruct((chunk, len(varies)), jnp.float64, sharding=batch)
        compiled = _run_values.lower(exp, poles, spec, **static).compile()
        return functools.partial(run_chunk, fn=functools.partial(compiled, exp, poles))

    sh = exp.reference.shaper      # the shaper's values, not a file's name: an edited file is another sweep
    key = fingerprint(cfg, [tuple(v) for v in varies], case.name, np.asarray(sh.amplitudes).tolist(),
                      np.asarray(sh.times).tolist(), redesign, chunk, run_identity())
    return SweepSetup(exp, varies, case, run_chunk, chunk, key, compile_chunk)


def _chunk_path(directory, i: int) -> Path:
    return Path(directory) / f"chunk_{i:06d}.npz"


def _save_chunk(directory, i: int, values: np.ndarray, metrics: dict, key: str) -> None:
    save_checked(_chunk_path(directory, i), fingerprint=np.asarray(key), values=values, **metrics)


def _load_chunk(directory, i: int, values: np.ndarray, key: str, names) -> dict | None:
    path = _chunk_path(directory, i)
    if not path.exists():
        return None
    z = load_checked(path, "sweep chunk")
    if "fingerprint" not in z or str(z["fingerprint"]) != key:
        raise ValueError(f"sweep chunk '{path}' belongs to a different sweep (other config, input file, "
                         f"ranges, samples, seed, chunk size, jflex version or device count); use another folder")
    if "values" not in z or not np.array_equal(z["values"], values) or any(
            k not in z or z[k].shape != (values.shape[0],) for k in names):
        raise ValueError(f"sweep chunk '{path}' does not hold this chunk's samples; delete it or use another folder")
    return {k: z[k] for k in names}


def run(s: SweepSetup, values: np.ndarray, *, checkpoint=None, resume: bool = False,
        progress: bool = True, on_chunk: Callable[[int], None] | None = None) -> tuple[dict, dict]:
    """All samples, chunk by chunk: ``(metrics, timing)``, metrics a dict of (S,) numpy arrays,
    timing ``{"wall_s", "compile_s", "run_s"}`` (s): the chunk function is compiled ahead of
    time, so ``run_s`` is the sweep after compilation (``wall_s`` = both).

    The last chunk is padded (repeating its last sample) to the fixed size and trimmed after.
    With ``checkpoint``, each finished chunk is saved (checksummed, under the folder's lock: a
    second sweep on the folder is refused); with ``resume``, saved chunks are verified and loaded
    instead of computed. ``on_chunk(i)`` is called after chunk ``i`` is computed (not loaded).
    Ctrl-C raises ``KeyboardInterrupt`` saying which chunk it stopped in.
    """
    if resume and checkpoint is None:
        raise ValueError("resume needs a checkpoint folder (the folder of the interrupted sweep)")
    snapped = on_grid(s.varies, values, s.experiment.dt)
    if not np.allclose(snapped, values, rtol=1e-9, atol=0):
        raise ValueError(f"a controller period or delay of the sweep is not a whole number of simulation.dt = "
                         f"{s.experiment.dt:g} s steps: round the values with jflex.runs._sweep.on_grid")
    if checkpoint is None:
        return _run_chunks(s, values, None, False, progress, on_chunk, s.fingerprint)
    values = np.ascontiguousarray(values, dtype=float)
    key = fingerprint(s.fingerprint, values.shape, hashlib.sha256(values.tobytes()).hexdigest())   # + the sample plan
    # over several processes, process 0 alone holds the folder and writes the chunks
    with folder_lock(checkpoint, "sweep", claim=True) if is_main_process() else contextlib.nullcontext():
        if not resume and any(Path(checkpoint).glob("chunk_*.npz")):
            raise ValueError(f"'{checkpoint}' already holds chunks of a sweep: resume it, or choose an empty folder")
        return _run_chunks(s, values, checkpoint, resume, progress, on_chunk, key)


def _run_chunks(s: SweepSetup, values, checkpoint, resume, progress, on_chunk, key: str):
    S = values.shape[0]
    n_chunks = -(-S // s.chunk)
    names = sweep_metric_names(s.experiment)
    parts: list[dict] = []
    t0 = time.perf_counter()
    compiled, compile_s = None, 0.0      # compiled at the first chunk that is not on disk
    bar = progress_bar(S, "sweep", "sample", progress and is_main_process())
    done = 0                # chunks finished (and saved, with a checkpoint)
    try:
        for i in range(n_chunks):
            v = values[i * s.chunk:(i + 1) * s.chunk]
            size = v.shape[0]
            full = np.concatenate([v, np.repeat(v[-1:], s.chunk - size, axis=0)]) if size < s.chunk else v
            got = _load_chunk(checkpoint, i, full, key, names) if resume else None
            if got is None:
                if compiled is None:
                    tc = time.perf_counter()
                    compiled = s.compile()
                    compile_s = time.perf_counter() - tc
                got = {k: np.asarray(a) for k, a in compiled(full).items()}
                if checkpoint is not None and is_main_process():
                    _save_chunk(checkpoint, i, full, got, key)
                done = i + 1
                if on_chunk is not None:
                    on_chunk(i)
            done = i + 1
            parts.append({k: a[:size] for k, a in got.items()})
            if bar is not None:
                bar.update(size)
    except KeyboardInterrupt as e:
        raise interrupted("chunk", done, n_chunks, checkpoint, "sweep", e) from None
    finally:
        if bar is not None:
            bar.close()
    metrics = {k: np.concatenate([p[k] for p in parts]) for k in names}
    wall = time.perf_counter() - t0
    return metrics, {"wall_s": wall, "compile_s": compile_s, "run_s": wall - compile_s}


def summarise(varies: list[Vary], values: np.ndarray, metrics: dict) -> dict:
    """Percentiles (over the samples that did not diverge), the worst case of each metric with
    its parameters, and the counts of diverged and unsettled samples."""
    ok = ~metrics["diverged"].astype(bool)
    out: dict = {"samples": int(values.shape[0]), "diverged": int((~ok).sum()),
                 "unsettled": int((~metrics["settled"].astype(bool)).sum()), "metrics": {}, "worst": {}}
    for k, a in metrics.items():
        if k in ("settled", "diverged") or not ok.any():
            continue
        a_ok = a[ok].astype(float)
        p = np.percentile(a_ok, [5, 50, 95])
        out["metrics"][k] = {"min": float(a_ok.min()), "p5": float(p[0]), "p50": float(p[1]),
                             "p95": float(p[2]), "max": float(a_ok.max()), "mean": float(a_ok.mean())}
        i = int(np.flatnonzero(ok)[np.argmax(a_ok)])
        out["worst"][k] = {"value": float(a[i]), "sample": i,
                           "params": {v.key: float(values[i, j]) for j, v in enumerate(varies)}}
    return out


def trajectory(s: SweepSetup, row, redesign: bool = False, cfg: Config | None = None, save_every: int = 10):
    """The saved `Trajectory` of one sample ``row`` of the sweep ``s`` (for the worst-case plot);
    ``cfg`` gives the observer poles when ``redesign``."""
    keys = tuple((v.field, v.index) for v in s.varies)
    values = np.asarray(row)[None, :]
    first = functools.partial(jax.tree_util.tree_map, lambda a: a[0])
    p = first(_plants_at(s.experiment.plant, keys, values))
    samp = _samplings_at(s.experiment.sampling, keys, values)
    exp = s.experiment.replace(plant=p, observer=jnp.asarray(s.experiment.observer),
                               sampling=None if samp is None else first(samp))
    if redesign:
        poles = jnp.asarray(observer_poles(cfg, 2 * p.n_dof - 1))
        exp = _redesigned(exp, p, poles, s.case.n_modes)
    return simulate_jit(exp, save_every=save_every)[1]
