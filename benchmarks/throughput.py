"""Throughput, accuracy, compile time and gradient cost of the closed-loop rollout.

Runs, in one process: jflex's vmapped rollout of the paper's two-mode closed loop over a batch
of plants (joint stiffnesses drawn ±10 %), a tight SciPy reference (DOP853, rtol 1e-10) for the
accuracy of every Table IV cell, SciPy ``solve_ivp`` RK45 and python-control
``input_output_response`` on the same closed loop, and the reverse-mode gradient of a scalar
loss of the batch with respect to plant and controller parameters (``grad_over_forward``: the
median over three gradient and forward runs timed alternately).

    python benchmarks/throughput.py --json FILE [--quick] [--batch B] [--t-final T] [--dt H] [--one-device]

On CPU the batch is sharded over one single-threaded XLA host device per core (set through
``XLA_FLAGS`` before JAX starts, unless ``XLA_FLAGS`` is already set or ``--one-device`` is
given): measured 1.4× faster than one device using every core, whose small kernels spend their
time synchronising threads.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import sys
import time

if "--one-device" not in sys.argv:
    from jflex.internal import use_host_devices

    use_host_devices()

import jax  # noqa: E402  (after XLA_FLAGS)
import numpy as np  # noqa: E402

import jflex  # noqa: E402
from jflex.internal import reference_rollout  # noqa: E402
from jflex import default_options, rollout  # noqa: E402
from _setup import forward_of, loss_of, stiffness_batch  # noqa: E402  (this folder's)


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    dev = jax.devices()[0]
    return (f"{cpu}, {os.cpu_count()} cores, jax {jax.__version__} on {len(jax.devices())} × "
            f"{dev.platform} ({dev.device_kind})")


def timed(f, *args, repeat=3, runs=None):
    """Median wall time of ``repeat`` calls (each call's time appended to ``runs``)."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(f(*args))
        times.append(time.perf_counter() - t)
    if runs is not None:
        runs.extend(times)
    return statistics.median(times)


def cells(m):
    return np.concatenate([np.asarray(m.q_max), np.asarray(m.dq_max), np.asarray(m.u_max)[..., None]], axis=-1)


def python_control_rollout(plant, design, ref, t_final, rtol):
    """The same closed loop as a python-control NonlinearIOSystem, observer included."""
    import control

    n, nx = plant.n_dof, 2 * plant.n_dof
    K = np.asarray(design.K)
    L, F, G, H = (np.asarray(a) for a in design.observer)
    fd = jax.jit(lambda q, dq, u: jflex.forward_dynamics(plant, q, dq, u))
    A_i, t_i = np.asarray(ref.shaper.amplitudes), np.asarray(ref.shaper.times)

    def upd(t, z, u, params):
        x, w = z[:nx], z[nx:]
        r = float(ref.move) * float(np.sum(A_i * (t_i <= t)))
        f = K[0] * r - K @ np.concatenate([[x[0]], L * x[0] + w])
        return np.concatenate([x[n:], np.asarray(fd(x[:n], x[n:], f)), F @ w + G * x[0] + H * f])

    sys = control.nlsys(upd, None, inputs=0, outputs=None, states=nx + nx - 1)
    T = np.linspace(0, t_final, int(t_final * 1000) + 1)
    return control.input_output_response(sys, T, 0, np.zeros(nx + nx - 1), solve_ivp_kwargs=dict(rtol=rtol, atol=1e-9))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", required=True)
    ap.add_argument("--quick", action="store_true", help="batch 64, 2 s horizon: under two minutes")
    ap.add_argument("--batch", type=int)
    ap.add_argument("--t-final", type=float)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--one-device", action="store_true", help="no host-device sharding on CPU")
    args = ap.parse_args()
    batch = args.batch or (64 if args.quick else 1024)
    t_final = args.t_final or (2.0 if args.quick else 10.0)

    cfg = jflex.resolve_config()
    d = jflex.design_from_config(cfg)
    plant, model = d.plant, jflex.linearize_jit(d.plant)
    ref, obs = jflex.case_inputs(d, "two_mode", cfg["simulation"]["move"], model)
    plants = stiffness_batch(plant, batch, nominal_first=True)     # sample 0 is the nominal plant
    opts = default_options(plant.n_links)
    forward = forward_of(rollout, ref, opts, t_final=t_final, dt=args.dt, observer=obs)

    fwd = jax.jit(forward)
    t0 = time.perf_counter()
    fwd.lower(plants, d).compile()
    compile_s = time.perf_counter() - t0                           # tracing + XLA compilation
    t0 = time.perf_counter()
    m = jax.block_until_ready(fwd(plants, d))
    first_call_s = time.perf_counter() - t0
    # the median of 7: this shared machine's speed was seen to drift by ±25 % over minutes
    fwd_runs = []
    fwd_s = timed(fwd, plants, d, repeat=7, runs=fwd_runs)
    # a new parameter value must not recompile
    traces = fwd._cache_size()
    jax.block_until_ready(fwd(jax.tree.map(lambda x: x * 1.01, plants), d))
    retraced = fwd._cache_size() != traces

    # accuracy: nominal and one perturbed plant against DOP853 at rtol 1e-10
    errs = []
    for i in (0, 1):
        p_i = jax.tree.map(lambda x: x[i], plants)
        r = reference_rollout(p_i, d, ref, t_final=t_final, observer=obs)
        rc = np.concatenate([r["q_max"], r["dq_max"], [r["u_max"]]])
        errs.append(np.max(np.abs(cells(m)[i] - rc) / np.abs(rc)))

    # SciPy RK45 and python-control on one rollout of the same closed loop
    t = time.perf_counter()
    rk = reference_rollout(plant, d, ref, t_final=t_final, observer=obs, method="RK45", rtol=1e-6, atol=1e-9)
    scipy_s = time.perf_counter() - t
    r0 = reference_rollout(plant, d, ref, t_final=t_final, observer=obs)
    rc0 = np.concatenate([r0["q_max"], r0["dq_max"], [r0["u_max"]]])
    rk_err = np.max(np.abs(np.concatenate([rk["q_max"], rk["dq_max"], [rk["u_max"]]]) - rc0) / np.abs(rc0))
    t = time.perf_counter()
    python_control_rollout(plant, d, ref, t_final, rtol=1e-6)
    pc_s = time.perf_counter() - t

    # gradient of a scalar loss w.r.t. plant and controller parameters
    grad = jax.jit(jax.grad(loss_of(forward), argnums=(0, 1)))
    jax.block_until_ready(grad(plants, d))
    # gradient and forward timed alternately, so that the ratio compares like minutes of this
    # drifting machine (a gradient timed after the forward runs has been seen in slower minutes)
    grad_runs, pair_fwd = [], []
    for _ in range(3):
        timed(grad, plants, d, repeat=1, runs=grad_runs)
        timed(fwd, plants, d, repeat=1, runs=pair_fwd)
    grad_s = statistics.median(grad_runs)
    ratios = [g / f for g, f in zip(grad_runs, pair_fwd)]
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    out = {
        "machine": machine(), "devices": len(jax.devices()), "batch": batch, "t_final": t_final, "dt": args.dt, "case": "two_mode",
        "jflex_sim_s_per_s": batch * t_final / fwd_s, "jflex_forward_s": fwd_s, "jflex_forward_runs_s": fwd_runs,
        "scipy_sim_s_per_s": t_final / scipy_s, "scipy_method": "RK45 rtol 1e-6", "scipy_max_rel_error": rk_err,
        "python_control_sim_s_per_s": t_final / pc_s, "python_control_method": "input_output_response rtol 1e-6",
        "max_rel_error": float(max(errs)), "compile_s": compile_s, "first_call_s": first_call_s, "recompiled_on_new_values": retraced,
        "grad_s": grad_s, "grad_runs_s": grad_runs, "grad_over_forward": statistics.median(ratios),
        "grad_over_forward_runs": ratios, "grad_peak_rss_mb": rss_mb,
    }
    out["ratio_vs_scipy"] = out["jflex_sim_s_per_s"] / out["scipy_sim_s_per_s"]
    out["ratio_vs_python_control"] = out["jflex_sim_s_per_s"] / out["python_control_sim_s_per_s"]
    with open(args.json, "w") as f:
        json.dump(out, f, indent=2)
    for k, v in out.items():
        print(f"{k:>28}: {v:.4g}" if isinstance(v, float) else f"{k:>28}: {v}")


if __name__ == "__main__":
    main()
