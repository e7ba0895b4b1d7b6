"""Reports of a design: terminal tables beside the paper's values, and the design's facts as JSON."""

from __future__ import annotations

import numpy as np

from . import _paper
from ..synthesis._design import Design, closed_loop_matrix
from ..synthesis._discrete_design import shaping_modes
from ..plant._linear import ctrb, linearize_jit, matrix_rank, obsv
from ..synthesis._margins import margins
from ..configuration._controller_section import sampling_from_config
from ..configuration._sections import Config, as_config, plain
from ..shaping import zvd


MISSING = "—"


def fixed(x: float | None, digits: int = 4, width: int = 0) -> str:
    """``x`` to ``digits`` decimals, right-aligned in ``width``; a value that rounds to zero is
    ``0.000…``, never ``-0.000…``; a missing value (None, NaN) is a dash, as the JSON's null."""
    if x is None or (isinstance(x, (float, np.floating)) and np.isnan(x)):
        return f"{MISSING:>{width}}"
    s = f"{x:.{digits}f}"
    if s.startswith("-") and float(s) == 0:
        s = s[1:]
    return f"{s:>{width}}"


def _fmt_c(z: complex, digits: int = 3) -> str:
    if abs(z.imag) < 1e-9 * max(1.0, abs(z)):
        return fixed(z.real, digits)
    return f"{fixed(z.real, digits)} {'+' if z.imag >= 0 else '-'} {fixed(abs(z.imag), digits)}i"


def _listed(x) -> float | list[float]:
    """A plant value as the config writes it: a number, or a list of numbers."""
    a = np.asarray(x, dtype=float)
    return float(a) if a.ndim == 0 else [float(v) for v in a]


def table1(cfg: Config | dict, plant=None) -> str:
    """Table I of the values used beside the paper's; with ``[plant.beam]`` the masses, lengths
    and stiffnesses are those of the beam's links (``plant``, the design's `Plant`)."""
    p = as_config(cfg).plant
    used = {k: plain(getattr(p, k)) for k in ("link_masses", "link_lengths", "joint_stiffness")}
    if p.beam is not None and plant is not None:
        used.update({k: _listed(getattr(plant, k)) for k in used})
    rows = [("Mass of the cart (kg)", p.cart_mass, _paper.TABLE1["cart_mass"]),
            ("Link masses (kg)", used["link_masses"], _paper.TABLE1["link_masses"]),
            ("Link lengths (m)", used["link_lengths"], _paper.TABLE1["link_lengths"]),
            ("Joint stiffness (N·m/rad)", used["joint_stiffness"], _paper.TABLE1["joint_stiffness"]),
            ("Gravity (m/s²)", p.gravity, "9.8 (not printed; docs/paper-notes.md)")]
    extra = [("Joint damping (N·m·s/rad)", plain(p.joint_damping)), ("Cart friction (N·s/m)", p.cart_friction),
             ("Cart Coulomb friction (N)", p.cart_coulomb), ("Cart stiction (N)", p.cart_stiction)]
    rows += [(name, v, "0 (none)") for name, v in extra if v and any(x != 0 for x in np.atleast_1d(v))]
    out = ["TABLE I — system parameters", f"  {'parameter':<28}{'used':<26}paper"]
    out += [f"  {name:<28}{str(v):<26}{ref}" for name, v, ref in rows]
    if p.cart_coulomb or p.cart_stiction:
        stiction = f", stiction {p.cart_stiction} N at v_st = {p.stribeck_velocity} m/s" if p.cart_stiction else ""
        out.append(f"  Coulomb friction ({p.cart_coulomb} N, v_s = {p.coulomb_velocity} m/s{stiction}) acts in "
                   f"the nonlinear plant only: the design is for the viscous terms")
    return "\n".join(out)


def _poles(poles) -> str:
    """The config's observer poles as given: ``[a, b, …]``, or a word such as ``auto``."""
    return poles if isinstance(poles, str) else f"[{', '.join(str(p) for p in poles)}]"


def table2(cfg: Config | dict, K, L, Ki=None) -> str:
    K, L, cfg = np.asarray(K), np.asarray(L), as_config(cfg)
    integral = f"   integral = {cfg.lqr.integral}" if Ki is not None else ""
    out = ["TABLE II — controller parameters",
           f"  Q = {plain(cfg.lqr.Q)}   R = {plain(cfg.lqr.R)}{integral}",
           f"  observer poles = {_poles(plain(cfg.observer.poles))}",
           f"  {'':<10}{'computed':>12}{'Section VI':>12}{'Table II':>10}"]
    for i, k in enumerate(K):
        s6 = _paper.SECTION6_K[i] if i < len(_paper.SECTION6_K) else float("nan")
        t2 = _paper.TABLE2_K[i] if i < len(_paper.TABLE2_K) else float("nan")
        out.append(f"  {'K[' + str(i) + ']':<10}{fixed(k, 4, 12)}{fixed(s6, 4, 12)}{fixed(t2, 2, 10)}")
    if Ki is not None:
        out.append(f"  {'K_i':<10}{fixed(float(Ki), 4, 12)}{'(on ∫(x − r) dt)':>22}")
    out.append(f"  {'':<10}{'computed':>12}{'paper':>12}")
    for i, v in enumerate(L):
        ref = _paper.OBSERVER_L[i] if i < len(_paper.OBSERVER_L) else float("nan")
        out.append(f"  {'L[' + str(i) + ']':<10}{fixed(v, 2, 12)}{fixed(ref, 2, 12)}")
    return "\n".join(out)


def eigen_block(ol, cl, ctrb_rank, obsv_rank, n) -> str:
    out = ["EIGENVALUES AND RANKS",
           f"  open loop   : {', '.join(_fmt_c(z) for z in ol)}",
           "  paper       : 0, 0, ±5.89i, ±638.92i",
           f"  closed loop : {', '.join(_fmt_c(z) for z in cl)}",
           "  paper       : -2.133 ± 2.138i, -0.213 ± 5.872i, -0.007 ± 638.925i",
           f"  rank ctrb = {ctrb_rank} of {n}, rank obsv (y = x) = {obsv_rank} of {n}"]
    return "\n".join(out)


def table3(shapers_json: list[dict]) -> str:
    out = ["TABLE III — ZVD shapers on the closed-loop modes (computed | paper)"]
    for j, s in enumerate(shapers_json):
        out.append(f"  mode {j + 1}: ω_n = {s['omega_n']:.4f} rad/s, ζ = {s['zeta']:.6f}")
        paper = _paper.TABLE3[j] if j < len(_paper.TABLE3) else None
        for i, (a, t) in enumerate(zip(s["amplitudes"], s["times"])):
            ref = f"{paper[0][i]:.4f} @ {paper[1][i]:.4f}" if paper and i < len(paper[0]) else ""
            out.append(f"    A{i + 1} = {a:.4f} @ t = {t:.4f} s   | {ref}")
    return "\n".join(out)


def table4(rows: dict, names: list[str]) -> str:
    """rows: case -> Table IV dict (or None if it diverged)."""
    cases = list(rows)
    out = ["TABLE IV — peaks of the closed loop: computed (paper) and % reduction vs unshaped",
           f"  {'variable':<17}" + "".join(f"{c:>26}" for c in cases)]
    base = rows.get("unshaped")
    for key in names:
        cells = []
        for c in cases:
            r = rows[c]
            if r is None:
                cells.append(f"{'diverged':>26}")
                continue
            v = r[key]
            j = _paper.TABLE4_KEYS.index(key) if key in _paper.TABLE4_KEYS else None
            paper = f"({fixed(_paper.TABLE4[c][j], 4)})" if j is not None and c in _paper.TABLE4 else ""
            red = ""
            if base is not None and c != "unshaped" and base[key] != 0:
                red = f" {100 * (base[key] - v) / base[key]:5.1f}%"
            cells.append(f"{fixed(v, 4, 10)} {paper:>9}{red:>6}" if red else f"{fixed(v, 4, 10)} {paper:>9}      ")
        out.append(f"  {key:<17}" + "".join(f"{c:>26}" for c in cells))
    return "\n".join(out)


def _eigs(A):
    e = np.linalg.eigvals(np.asarray(A))
    return e[np.lexsort((e.imag, np.abs(e)))]


def _pairs(eigs) -> list[list[float]]:
    return [[float(z.real), float(z.imag)] for z in eigs]


def design_report(cfg: Config | dict, d: Design) -> dict:
    """The design chain's facts as JSON: eigenvalues, ranks, gains and the ZVD shaper of every
    closed-loop mode (Tables II–III)."""
    model = linearize_jit(d.plant)
    wn, zeta = shaping_modes(d, sampling_from_config(cfg), model)   # the sampled loop's, designed for its rate
    shapers = [{"omega_n": float(w), "zeta": float(z), "amplitudes": np.asarray(s.amplitudes).tolist(),
                "times": np.asarray(s.times).tolist()}
               for w, z, s in zip(np.asarray(wn), np.asarray(zeta), [zvd(w, z) for w, z in zip(wn, zeta)])]
    return {"config": as_config(cfg).to_dict(),
            "open_loop_eigs": _pairs(_eigs(model.A)),
            "closed_loop_eigs": _pairs(_eigs(closed_loop_matrix(d, model))),
            "ctrb_rank": matrix_rank(ctrb(model.A, model.B)),
            "obsv_rank": matrix_rank(obsv(model.A, model.C)),
            "lqr_gain": np.asarray(d.K).tolist(),
            **({} if d.Ki is None else {"integral_gain": float(d.Ki)}),
            "observer_gain": np.asarray(d.observer.L).tolist(),
            "observer_error_eigs": _pairs(_eigs(d.observer.F)),
            "shapers": shapers, "n_states": int(model.A.shape[0]),
            "margins": margins(d, model)}


def margin_line(name: str, r: dict) -> str:
    """One loop's margins (`jflex.stability_margins`) on a line; an unstable loop says so."""
    gm = "∞" if r["gain_margin_db"] == float("inf") else f"{fixed(r['gain_margin_db'], 2)} dB"
    line = (f"  {name:<16} gain {gm:>9}, phase {fixed(r['phase_margin_deg'], 2):>6}° at "
            f"{fixed(r['crossover_rad_s'], 3)} rad/s, delay "
            f"{fixed(None if r['delay_margin_s'] is None else 1e3 * r['delay_margin_s'], 3)} ms, "
            f"disk {fixed(r['disk_margin'], 4)}")
    return line if r.get("closed_loop_stable", True) else line + " — closed loop UNSTABLE: no margin holds"


def margins_block(m: dict) -> str:
    """The stability margins of both loops (broken at the plant input), one line each."""
    out = ["STABILITY MARGINS — loop broken at the plant input"]
    for name, k in (("observer-based", "observer"), ("full-state LQR", "state_feedback")):
        out.append(margin_line(name, m[k]))
    return "\n".join(out)
