"""Configuration: the paper's defaults, TOML files, ``--set KEY=VALUE`` overrides, validation.

A config is written as a nested dict of TOML values. Every section is a `jflex.schema.Section` (its
name, defaults and check): jflex's own (`own_sections`, their defaults `DEFAULTS`) and those a
package on top plugs in under the entry-point group ``jflex.config``, so `config_defaults` is the
one schema of every installed section and `validate_config` checks them all alike.
`resolve_config` merges overrides onto it, refuses unknown keys and ill-typed values with
one-line ``ValueError`` messages and returns the `Config` (`jflex.configuration._sections`) that
the code below reads; `plant_from_config` and friends turn sections into pytrees.
"""

from __future__ import annotations

import copy
import os
import tomllib
from importlib.metadata import entry_points

import numpy as np

from ..plant._plant import Plant, make_plant
from ..io._budget import steps_of
from ..io._input_files import read_text
from ..schema import Section, integer, number, number_list
from ..shaping import Shaper, checked_shaper
from ._controller_section import check_controller_section
from ._sections import DEFAULTS, Config, as_config, raw_of

# the cart's friction law (`jflex.Plant`): viscous, Coulomb and its smoothing, the Stribeck term
FRICTION_KEYS = ("cart_friction", "cart_coulomb", "coulomb_velocity", "cart_stiction", "stribeck_velocity")



def plugin_sections() -> list[Section]:
    """The config sections that installed packages plug in (entry-point group ``jflex.config``)."""
    return [ep.load() for ep in sorted(entry_points(group="jflex.config"), key=lambda e: e.name)]


def config_defaults() -> dict:
    """Every section's defaults: jflex's own (`DEFAULTS`) and each plugged-in section's."""
    return {s.name: copy.deepcopy(s.defaults) for s in (*own_sections(), *plugin_sections())}


def _merge(base: dict, new: dict, path: str = "") -> dict:
    out = copy.deepcopy(base)
    for key, val in new.items():
        where = f"{path}{key}"
        if path == "plant." and key == "beam":
            earlier = base.get("beam") if isinstance(base.get("beam"), dict) else {}
            out[key] = _beam_table({**earlier, **val} if isinstance(val, dict) else val)
            continue
        if key not in base:
            known = ", ".join(sorted(base))
            raise ValueError(f"unknown config key '{where}' (known keys here: {known})")
        if isinstance(base[key], dict):
            if not isinstance(val, dict):
                raise ValueError(f"config key '{where}' must be a table, got {val!r}")
            out[key] = _merge(base[key], val, where + ".")
        else:
            out[key] = val
    return out


def _beam_table(val) -> dict:
    """``[plant.beam]``: a uniform beam given by length, EI, rho_A and n_links (see `jflex.plant._beam`)."""
    from ..plant._beam import BEAM_KEYS, BEAM_OPTIONAL

    if not isinstance(val, dict):
        raise ValueError(f"config key 'plant.beam' must be a table with {', '.join(BEAM_KEYS)}, got {val!r}")
    unknown = sorted(set(val) - set(BEAM_KEYS) - set(BEAM_OPTIONAL))
    if unknown:
        raise ValueError(f"unknown config key 'plant.beam.{unknown[0]}' (known keys here: "
                         f"{', '.join(BEAM_KEYS + BEAM_OPTIONAL)})")
    missing = [k for k in BEAM_KEYS if k not in val]
    if missing:
        raise ValueError(f"plant.beam needs {', '.join(missing)} (a beam is given by {', '.join(BEAM_KEYS)})")
    return dict(val)


def parse_set(item: str) -> tuple[list[str], object]:
    """Parse ``KEY=VALUE`` with VALUE a TOML literal (``plant.gravity=9.81``, ``lqr.R=10``)."""
    if "=" not in item:
        raise ValueError(f"--set '{item}' is malformed: expected KEY=VALUE with VALUE a TOML literal")
    if "\n" in item or "\r" in item:
        raise ValueError(f"override {item!r} holds a line break: give one KEY=VALUE per --set")
    key, text = item.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ValueError(f"--set '{item}' is malformed: the key must be dotted, like plant.gravity")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except ValueError:      # TOMLDecodeError, or an integer of more digits than Python converts
        shown = text if len(text) <= 60 else text[:60] + "…"
        raise ValueError(f"--set '{key}={shown}': '{shown}' is not a TOML literal (try 9.81, [1, 2] or \"text\")") from None
    return key.split("."), value


def _nest(keys: list[str], value) -> dict:
    out: dict = value
    for k in reversed(keys):
        out = {k: out}
    return out


def load_toml(path) -> dict:
    where = f"config file '{path}'"
    if str(path) == "":
        raise ValueError("--config '' is empty: give a TOML file")
    if not os.path.lexists(path):
        raise ValueError(f"{where} does not exist")
    text = read_text(path, where)
    try:
        return tomllib.loads(text)
    except ValueError as e:     # TOMLDecodeError, or an integer of more digits than Python converts
        raise ValueError(f"{where} is not valid TOML: {e}") from None


def resolve_config(path=None, sets=(), base: dict | Config | None = None, designs: bool = True) -> Config:
    """Defaults (or ``base``) ← TOML file ← each ``--set`` in order; validated. Returns the `Config`.

    Every section is checked, also by a command that uses only some of them; ``designs=False``
    (a command that designs no controller: modes, excite, identify) checks ``lqr.Q`` and
    ``observer.poles`` as values without asking them to fit the plant's size.
    """
    cfg = config_defaults() if base is None else copy.deepcopy(raw_of(base))
    if path is not None:
        cfg = _merge(cfg, load_toml(path))
    for item in sets:
        keys, value = parse_set(item)
        cfg = _merge(cfg, _nest(keys, value))
    validate_config(cfg, designs)
    return Config(cfg)


def config_with(cfg: dict | Config, changes: dict, designs: bool = True, validate: bool = True) -> Config:
    """``cfg`` with the nested tables of ``changes`` merged onto it (``{"lqr": {"R": 10.0}}``; an
    unknown key is refused), validated as `resolve_config` validates unless not ``validate``
    (a probe of a validated config, such as the same run at half the step)."""
    merged = _merge(raw_of(cfg), changes)
    return resolve_config(base=merged, designs=designs) if validate else Config(merged)


def plant_from_config(cfg: Config | dict) -> Plant:
    """The `Plant` of a resolved config's ``[plant]`` section."""
    p = raw_of(cfg)["plant"]
    friction = {key: number(p[key], f"plant.{key}") for key in FRICTION_KEYS}
    damping = number_list(p["joint_damping"], "plant.joint_damping") or None
    _check_plant_range(p)
    if "beam" in p:
        from ..plant._beam import beam_plant

        if damping is not None:
            raise ValueError("plant.joint_damping is set beside [plant.beam]: a beam's damping is "
                             "plant.beam.damping (s), each joint's damping that many seconds times its stiffness")
        return beam_plant(**p["beam"], cart_mass=number(p["cart_mass"], "plant.cart_mass"),
                          gravity=number(p["gravity"], "plant.gravity"), **friction)
    return make_plant(
        number(p["cart_mass"], "plant.cart_mass"),
        number_list(p["link_masses"], "plant.link_masses"),
        number_list(p["link_lengths"], "plant.link_lengths"),
        number_list(p["joint_stiffness"], "plant.joint_stiffness"),
        number(p["gravity"], "plant.gravity"),
        damping, **friction)


# a plant value's magnitude (SI units), when not zero: beyond these the model's products
# (stiffness over mass times length squared, and their squares in the eigen-solvers) leave float64
PLANT_RANGE = (1e-50, 1e50)


def _check_plant_range(p: dict, prefix: str = "plant") -> None:
    """Every number of ``[plant]`` (and ``[plant.beam]``) is zero or within `PLANT_RANGE`."""
    lo, hi = PLANT_RANGE
    for key, v in p.items():
        if isinstance(v, dict):
            _check_plant_range(v, f"{prefix}.{key}")
            continue
        for x in v if isinstance(v, list) else [v]:
            if isinstance(x, (int, float)) and not isinstance(x, bool) and x != 0 and not lo <= abs(x) <= hi:
                raise ValueError(f"{prefix}.{key} = {v!r} is out of range: a plant value is 0 or of "
                                 f"magnitude {lo:g} … {hi:g} (SI units), so that the model stays within float64")


# the magnitudes of LQR weights (Q's entries up to the largest, R's from the smallest): beyond,
# the Riccati solution's products leave float64
WEIGHT_RANGE = (1e-50, 1e50)


def weight_matrix(value, n: int, where: str, definite: bool) -> np.ndarray:
    """Q or R from a config value: a number, a diagonal list, or a full matrix; validated."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value]
    def numbers(v):
        return all(numbers(x) for x in v) if isinstance(v, list) else (
            isinstance(v, (int, float)) and not isinstance(v, bool))
    try:
        arr = np.asarray(value, dtype=float) if isinstance(value, list) and numbers(value) else None
    except ValueError:          # ragged rows
        arr = None
    if arr is None or arr.dtype == object:
        raise ValueError(f"{where} = {value!r} is invalid: expected a diagonal list or an {n}x{n} matrix")
    if arr.ndim == 1:
        if arr.size != n:
            raise ValueError(f"{where} has {arr.size} diagonal entries, expected {n} (one per state; "
                             f"or {where} = \"auto\")" if n > 1 else f"{where} has {arr.size} entries, expected 1")
        arr = np.diag(arr)
    if arr.shape != (n, n):
        raise ValueError(f"{where} has shape {arr.shape}, expected ({n}, {n}) or a diagonal of {n}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{where} contains non-finite values")
    if np.max(np.abs(arr)) > WEIGHT_RANGE[1] or (definite and np.min(np.abs(np.diag(arr))) < WEIGHT_RANGE[0]):
        raise ValueError(f"{where} = {value!r} is out of range: a weight's magnitude lies within "
                         f"{WEIGHT_RANGE[0]:g} … {WEIGHT_RANGE[1]:g} (the Riccati solve multiplies them)")
    if not np.allclose(arr, arr.T, rtol=1e-12, atol=0):
        raise ValueError(f"{where} is not symmetric; a symmetric matrix is required")
    eig = np.linalg.eigvalsh(arr)
    scale = max(1.0, float(np.max(np.abs(eig))))
    if definite and np.min(eig) <= 0:
        raise ValueError(f"{where} = {value!r} is not positive definite (smallest eigenvalue {np.min(eig):.3g})")
    if not definite and np.min(eig) < -1e-12 * scale:
        raise ValueError(f"{where} = {value!r} is not positive semi-definite (smallest eigenvalue {np.min(eig):.3g})")
    return arr


def integral_weight(cfg: Config | dict) -> float | None:
    """``lqr.integral``: the weight on the integral of the cart position's error, None for 0 (no
    integral action); a negative, non-finite or out-of-range weight is refused."""
    W = number(raw_of(cfg)["lqr"]["integral"], "lqr.integral", "a number ≥ 0 (0: no integral action)", lo=0)
    if W > WEIGHT_RANGE[1] or 0 < W < WEIGHT_RANGE[0]:
        raise ValueError(f"lqr.integral = {W!r} is out of range: a weight's magnitude lies within "
                         f"{WEIGHT_RANGE[0]:g} … {WEIGHT_RANGE[1]:g} (the Riccati solve multiplies them), or 0")
    return W or None


def integral_band(cfg: Config | dict) -> float | None:
    """``lqr.integral_band`` (m), None for 0 (the integrand ungated); refused without integral action."""
    b = number(raw_of(cfg)["lqr"]["integral_band"], "lqr.integral_band", "a number ≥ 0 (m; 0: ungated)", lo=0)
    if b and not integral_weight(cfg):
        raise ValueError(f"lqr.integral_band = {b!r} gates an integral action, but lqr.integral = 0 (none)")
    return b or None


AUTO = "auto"


def auto_Q(n_states: int) -> np.ndarray:
    """``lqr.Q = "auto"``: the paper's weights on the cart position (5000), the first link
    angle (500) and the cart velocity (20), zero elsewhere — for a pole of any number of links
    (for two links it is the paper's Q)."""
    N = n_states // 2 - 1
    q = np.zeros(n_states)
    q[0], q[1], q[N + 1] = 5000.0, 500.0, 20.0
    return np.diag(q)


def auto_poles(n_unmeasured: int) -> np.ndarray:
    """``observer.poles = "auto"``: -20 and the pairs -(20 + 6k) ± (40 + 25k)i, k = 0 … N−1,
    for the 2N+1 unmeasured states of an N-link pole (the rule of benchmarks/scaling.py; for
    two links -20, -20 ± 40i, -26 ± 65i, close to the paper's -20, -22 ± 60i, -60 ± 69i)."""
    N = (n_unmeasured - 1) // 2
    pairs = [complex(-(20 + 6 * k), s * (40 + 25 * k)) for k in range(N) for s in (1, -1)]
    return np.asarray([-20.0 + 0j] + pairs)


def lqr_Q(cfg: Config | dict, n_states: int) -> np.ndarray:
    """Q of a config: a number, a diagonal, a full matrix, or ``"auto"`` (`auto_Q`)."""
    Q = raw_of(cfg)["lqr"]["Q"]
    if Q == AUTO:
        return auto_Q(n_states)
    return weight_matrix(Q, n_states, "lqr.Q", definite=False)


def observer_poles(cfg: Config | dict, n_unmeasured: int) -> np.ndarray:
    from ..synthesis._place import validate_poles

    raw = raw_of(cfg)["observer"]["poles"]
    if raw == AUTO:
        return validate_poles(auto_poles(n_unmeasured), n_unmeasured, "observer.poles")
    if not isinstance(raw, list):
        raise ValueError(f"observer.poles = {raw!r} is invalid: expected a list like [\"-20\", \"-22+60j\"]")
    vals = []
    for v in raw:
        if isinstance(v, bool):
            raise ValueError(f"observer.poles entry {v!r} is not a number (write complex poles as \"-22+60j\")")
        try:
            vals.append(complex(v.replace(" ", "")) if isinstance(v, str) else complex(v))
        except (ValueError, TypeError):
            raise ValueError(f"observer.poles entry {v!r} is not a number (write complex poles as \"-22+60j\")") from None
    poles = validate_poles(vals, n_unmeasured, "observer.poles")
    if np.any(poles.real >= 0):
        raise ValueError(f"observer.poles = {[str(v) for v in raw]} is invalid: every pole needs a negative real "
                         f"part (an observer with a pole at Re ≥ 0 does not converge)")
    return poles


def shaper_from_config(cfg: Config | dict, horizon: bool = True) -> Shaper | None:
    """The config's ``[shaper]`` (``amplitudes``, ``times``), None when it is empty; with
    ``horizon``, an impulse at or beyond ``simulation.t_final`` is refused: it never acts (``jflex
    tune`` warns when it writes such a shaper: a ``tuning.shaper.max_duration`` beyond
    ``simulation.t_final``)."""
    cfg = raw_of(cfg)
    s = cfg.get("shaper", {})
    if s.get("amplitudes") in (None, []) and s.get("times") in (None, []):
        return None
    for key in ("amplitudes", "times"):
        if not isinstance(s[key], list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                    for v in s[key]):
            raise ValueError(f"shaper.{key} = {s[key]!r} is invalid: expected a list of numbers")
    shaper = checked_shaper(s["amplitudes"], s["times"], "[shaper]")
    t_final = float(cfg["simulation"]["t_final"]) if horizon else np.inf
    last = float(np.max(np.asarray(shaper.times)[np.asarray(shaper.amplitudes) > 0]))
    if last >= t_final:
        raise ValueError(f"[shaper]: an impulse at t = {last:.6g} s (shaper.times) is at or beyond the horizon "
                         f"simulation.t_final = {t_final:g} s, so it never acts; shorten the shaper or raise "
                         f"simulation.t_final")
    return shaper


def sensors_from_config(cfg: Config | dict) -> dict:
    """The recorded outputs' noise and rounding: ``x_noise`` (m), ``encoder`` (m), ``theta_noise`` (rad)."""
    cfg = raw_of(cfg)
    x_noise = number(cfg["simulation"]["noise_std"], "simulation.noise_std", "a number ≥ 0 (m)", lo=0)
    enc = number(cfg["controller"]["encoder_resolution"], "controller.encoder_resolution", "a number ≥ 0 (m)", lo=0)
    theta = number(cfg["sensors"]["theta_noise"], "sensors.theta_noise", "a number ≥ 0 (rad)", lo=0)
    return {"x_noise": x_noise, "encoder": enc, "theta_noise": theta}


def validate_config(cfg: Config | dict, designs: bool = True) -> None:
    """Check every section that can be checked without designing anything (``designs``: also
    that ``lqr.Q`` and ``observer.poles`` fit the plant's states): jflex's own sections and the
    plugged-in ones by one mechanism, each `Section`'s ``validate`` in turn, given the `Config`."""
    cfg = as_config(cfg)
    for section in (*own_sections(designs), *plugin_sections()):
        section.validate(cfg)


def own_sections(designs: bool = True) -> list[Section]:
    """jflex's own sections as `Section` objects, in `DEFAULTS`' order (``designs`` as in `validate_config`)."""
    checks = {"plant": plant_from_config, "lqr": lambda cfg: _check_lqr(cfg, designs),
              "observer": lambda cfg: _check_observer(cfg, designs), "simulation": _check_simulation,
              "shaper": shaper_from_config, "sensors": sensors_from_config, "controller": _check_controller}
    return [Section(name, DEFAULTS[name], checks[name]) for name in DEFAULTS]


def _check_lqr(cfg: Config, designs: bool) -> None:
    n = 2 * plant_from_config(cfg).n_dof
    lqr = raw_of(cfg)["lqr"]
    lqr_Q(cfg, n if designs else _own_size(lqr["Q"], n))
    weight_matrix(lqr["R"], 1, "lqr.R", definite=True)
    integral_weight(cfg)
    integral_band(cfg)


def _check_observer(cfg: Config, designs: bool) -> None:
    n = 2 * plant_from_config(cfg).n_dof
    observer_poles(cfg, n - 1 if designs else _own_size(raw_of(cfg)["observer"]["poles"], n - 1))


def _check_simulation(cfg: Config) -> None:
    sim = raw_of(cfg)["simulation"]
    for key in ("t_final", "dt", "bound"):
        if number(sim[key], f"simulation.{key}", "a positive number") <= 0:
            raise ValueError(f"simulation.{key} = {sim[key]!r} is invalid: it must be positive")
    if sim["dt"] > sim["t_final"]:
        raise ValueError(f"simulation.dt = {sim['dt']} is larger than simulation.t_final = {sim['t_final']}")
    steps_of(sim["t_final"], sim["dt"])     # a count of steps that fits (t_final / dt may overflow to inf)
    steps = sim["t_final"] / sim["dt"]
    if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
        raise ValueError(f"simulation.t_final = {sim['t_final']} is not a whole number of steps "
                         f"simulation.dt = {sim['dt']}; choose t_final as a multiple of dt")
    for key in ("saturation", "noise_std", "settle_x_tol", "settle_theta_tol_deg"):
        if number(sim[key], f"simulation.{key}", "a non-negative number") < 0:
            raise ValueError(f"simulation.{key} = {sim[key]!r} is invalid: it must be ≥ 0")
    number(sim["move"], "simulation.move")
    integer(sim["noise_seed"], "simulation.noise_seed", 0)
    ang = number_list(sim["initial_angles"], "simulation.initial_angles")
    n_links = plant_from_config(cfg).n_links
    if ang and len(ang) != n_links:
        raise ValueError(f"simulation.initial_angles has {len(ang)} values, expected {n_links} (one per link) or []")


def _check_controller(cfg: Config) -> None:
    check_controller_section(cfg, plant_from_config(cfg))


def _own_size(value, n: int) -> int:
    """The size a list value gives itself (its length), else ``n``."""
    return len(value) if isinstance(value, list) and value else n


def to_toml(cfg: dict | Config) -> str:
    """Serialise a config (a `Config`, or a dict of numbers, strings, lists, nested tables) as
    TOML; a None value (an optional key not given) is left out."""
    cfg = raw_of(cfg)

    def lit(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(lit(x) for x in v) + "]"
        if isinstance(v, float):
            return repr(v)
        return str(v)

    lines: list[str] = []

    def table(prefix, d):
        # None: an optional key left out (TOML has no null)
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict) and v is not None}
        if scalars or not prefix:
            if prefix:
                lines.append(f"[{prefix}]")
            lines.extend(f"{k} = {lit(v)}" for k, v in scalars.items())
            lines.append("")
        for k, v in d.items():
            if isinstance(v, dict):
                table(f"{prefix}.{k}" if prefix else k, v)

    table("", cfg)
    return "\n".join(lines).strip() + "\n"
