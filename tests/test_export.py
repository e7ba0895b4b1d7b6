"""``jflex export``: the digital controller as C99, compiled with the system compiler and proven
equal to the controller jflex simulates, in jflex's own loop and on its check record.

Tolerances. Every float64 realisation of a law rounds, and some laws amplify rounding: the
reduced-order observer's state is of order 10⁴ against estimates of order 1 (L to 4e4 for the
paper's design, to 3e6 with a non-normal Φ, ‖Φ¹⁰‖ = 8.5e4, for the discrete design at 5 ms). The
same C source compiled with and without FMA contraction differs by 5.2e-12 of the peak force for
the paper's design at 1 ms and by 5.4e-9 for the discrete one. So each comparison is against
this floor, measured here: the same run with every measurement the C code reads moved by one
unit in the last place (random signs), the running maximum of the force's change; jflex and C
must agree within `FLOOR_TIMES` of it (and of 1e-12 of the peak force, which is what a
well-conditioned law reaches). Table IV's cells to 1e-9, or to the floor's share of the peak
force where that is larger.

Some controllers are unstable on their own (the discrete design with a 2 ms delay; the co-design
with integral action and friction compensation): fed a record open-loop, their rounding grows
without bound, so the check record is compared where its floor is below 1e-6 of the peak force.
"""

import json
import os
import subprocess

import numpy as np
import pytest

import jflex
from jflex.cli import main

from _c_loop import WARNINGS, Controller, build, compilers, forces, loop_metrics

FORCE_TOL = 2e-11       # of the peak force, for the sanitizer run (the paper's design with an integral)
FLOOR_TIMES = 10.0
CELL_TOL = 1e-9
SHORT = ["--set", "simulation.t_final=3.0"]
CASES = {
    "paper-1ms": ["--set", "controller.sample_period=0.001"],
    "discrete-5ms": ["--set", "controller.sample_period=0.005", "--set", 'controller.design="discrete"'],
    "delay-2ms-discrete": ["--set", "controller.sample_period=0.005", "--set", "controller.delay=0.002",
                           "--set", 'controller.design="discrete"'],
    "encoder-10um": ["--set", "controller.sample_period=0.001", "--set", "controller.encoder_resolution=1e-5"],
    "codesign-integral-compensation": ["--config", "docs/identify/codesign.toml", "--case", "tuned",
                                       "--set", "controller.sample_period=0.001"],
}
CELLS = ("q_max", "dq_max", "u_max", "t_settle")

pytestmark = pytest.mark.skipif(not compilers(), reason="no C compiler")


def _export(tmp_path, argv, prefix="ctrl", precision="double"):
    out = tmp_path / f"out-{precision}"
    code = main(["export", *argv, *SHORT, "--out", str(out), "--prefix", prefix, "--precision", precision])
    assert code == 0
    return out


def _experiment(argv):
    config = argv[argv.index("--config") + 1] if "--config" in argv else None
    sets = [argv[i + 1] for i, a in enumerate(argv) if a == "--set"] + ["simulation.t_final=3.0"]
    case = argv[argv.index("--case") + 1] if "--case" in argv else "two_mode"
    return jflex.experiment(jflex.resolve_config(config, sets), case)


def rounding_floor(ctrl, x_measured, peak: float) -> np.ndarray:
    """The running maximum over the record of the C law's force change when its input moves by one
    unit in the last place (two draws of random signs), at least 1e-12 of ``peak``."""
    u0 = forces(ctrl, x_measured, 1.0)
    rng = np.random.default_rng(0)
    moved = [forces(ctrl, x_measured + rng.choice([-1.0, 1.0], x_measured.size) * np.spacing(x_measured), 1.0)
             for _ in range(2)]
    return np.maximum(np.maximum.accumulate(np.max(np.abs(np.array(moved) - u0), axis=0)), 1e-12 * peak)


def assert_within_floor(u, reference, floor) -> None:
    ratio = np.abs(u - reference) / floor
    assert np.max(ratio) <= FLOOR_TIMES, (np.max(ratio), int(np.argmax(ratio)), np.max(floor))


def _check_rows(out, prefix="ctrl"):
    lines = [line for line in (out / f"{prefix}_check.csv").read_text().splitlines() if not line.startswith("#")]
    assert lines[0] == "time,x_measured,u"
    return np.array([[float(v) for v in line.split(",")] for line in lines[1:]])


@pytest.mark.parametrize("name", list(CASES))
def test_the_exported_controller_equals_jflex_in_the_loop_and_on_its_check_record(name, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(os.path.dirname(os.path.dirname(__file__)))    # the configs' paths are the repository's
    argv = CASES[name]
    out = _export(tmp_path, argv)
    capsys.readouterr()
    ctrl = Controller(build(out, "ctrl"), "ctrl")
    rows = _check_rows(out)
    peak = np.max(np.abs(rows[:, 2]))
    floor = rounding_floor(ctrl, rows[:, 1], peak)
    replayable = floor < 1e-6 * peak
    assert replayable[:50].all()          # measured: the discrete design with a 2 ms delay for 58 samples (0.29 s)
    assert_within_floor(forces(ctrl, rows[:, 1], 1.0)[replayable], rows[replayable, 2], floor[replayable])

    exp = _experiment(argv)
    mc, tc = loop_metrics(exp, ctrl, monkeypatch)
    _, tjit = loop_metrics(exp, ctrl, monkeypatch, jitter=True)
    mj, tj = jflex.simulate(exp, save_every=1)
    uc, uj = np.asarray(tc.u), np.asarray(tj.u)
    floor = np.maximum(np.maximum.accumulate(np.abs(np.asarray(tjit.u) - uc)), 1e-12 * peak)
    assert_within_floor(uc, uj, floor)
    # the cells to 1e-9, or to the rounding floor's share of the peak force where that is larger
    rtol = max(CELL_TOL, FLOOR_TIMES * float(np.max(floor)) / peak)
    for cell in CELLS:
        a, b = np.asarray(getattr(mc, cell)), np.asarray(getattr(mj, cell))
        np.testing.assert_allclose(a, b, rtol=rtol, atol=0, err_msg=cell)


def test_single_precision_keeps_table_iv_within_a_tenth_of_a_percent(tmp_path, monkeypatch, capsys):
    argv = CASES["paper-1ms"]
    ctrl = Controller(build(_export(tmp_path, argv, precision="float"), "ctrl"), "ctrl")
    capsys.readouterr()
    exp = _experiment(argv)
    mf, _ = loop_metrics(exp, ctrl, monkeypatch)
    mj, _ = jflex.simulate(exp)
    for cell in ("q_max", "dq_max", "u_max"):
        a, b = np.asarray(getattr(mf, cell)), np.asarray(getattr(mj, cell))
        big = np.abs(b) > 1e-6 * np.max(np.abs(b))          # the cells of a motion, not of rounding
        np.testing.assert_allclose(a[big], b[big], rtol=1e-3, err_msg=cell)


DRIVER = """#include <stdio.h>
#include "ctrl.h"
static const double X[] = {%s};
int main(void) {
    ctrl_state s;
    unsigned long i;
    ctrl_init(&s, 0.0);
    ctrl_move(&s, 1.0);
    for (i = 0; i < sizeof X / sizeof X[0]; ++i) printf("%%.17g\\n", ctrl_step(&s, X[i]));
    return 0;
}
"""


@pytest.mark.parametrize("compiler", compilers())
def test_the_code_compiles_cleanly_and_runs_clean_under_the_sanitizers(compiler, tmp_path, capsys):
    out = _export(tmp_path, CASES["codesign-integral-compensation"][:0] + ["--set", "controller.sample_period=0.001",
                                                                            "--set", "lqr.integral=50"])
    capsys.readouterr()
    rows = _check_rows(out)[:1500]
    (out / "driver.c").write_text(DRIVER % ", ".join(repr(float(x)) for x in rows[:, 1]))
    exe = tmp_path / "driver"
    flags = [*WARNINGS, "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g"]
    built = subprocess.run([compiler, *flags, "-o", str(exe), str(out / "driver.c"), str(out / "ctrl.c"), "-lm"],
                           capture_output=True, text=True)
    if built.returncode and "sanitize" in built.stderr:
        pytest.skip(f"{compiler} has no sanitizer runtime here")
    assert built.returncode == 0, built.stderr
    ran = subprocess.run([str(exe)], capture_output=True, text=True, timeout=120)
    assert ran.returncode == 0 and ran.stderr == "", ran.stderr
    u = np.array([float(v) for v in ran.stdout.split()])
    assert np.max(np.abs(u - rows[:, 2])) <= FORCE_TOL * np.max(np.abs(rows[:, 2]))


def test_the_files_name_the_version_and_the_json_holds_every_number(tmp_path, capsys):
    out = _export(tmp_path, CASES["delay-2ms-discrete"])
    capsys.readouterr()
    head = (out / "ctrl.h").read_text()
    assert f'#define CTRL_JFLEX_VERSION "{jflex.__version__}"' in head
    assert "#define CTRL_PERIOD 0.005" in head and "#define CTRL_DELAY 0.002" in head
    numbers = json.loads((out / "ctrl.json").read_text())
    assert numbers["jflex_version"] == jflex.__version__ and numbers["design"] == "discrete"
    assert numbers["period_s"] == 0.005 and numbers["delay_s"] == 0.002 and numbers["Ku"]["value"] != 0
    assert len(numbers["K"]["value"]) == 6 and len(numbers["L"]["value"]) == 5
    assert jflex.__version__ in (out / "ctrl.c").read_text().splitlines()[0]


def test_jflex_version_prints_the_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"jflex {jflex.__version__}"


@pytest.mark.parametrize("argv, words", [
    (["--set", "simulation.t_final=3.0"], ("continuous", "controller.sample_period")),
    (["--set", "controller.sample_period=0.001", "--prefix", "2ctrl"], ("--prefix '2ctrl'", "C identifier")),
    (["--set", "controller.sample_period=0.001", "--prefix", "int"], ("--prefix 'int'",)),
    (["--set", "controller.sample_period=0.001", "--prefix", "a-b"], ("--prefix 'a-b'",)),
    (["--set", "controller.sample_period=0.001", "--case", "four_mode"], ("case 'four_mode' is unknown",)),
    (["--set", "controller.sample_period=0.001", "--case", "unshaped"], ("full-state feedback",)),
    (["--set", "controller.sample_period=0.001", "--out", "afile"], ("--out 'afile'", "a file")),
])
def test_bad_input_is_refused_in_one_line_before_anything_is_written(argv, words, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("")
    if "--out" not in argv:
        argv = argv + ["--out", "exported"]
    assert main(["export", *argv]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and err[0].startswith("jflex: error:"), err
    for w in words:
        assert w in err[0], (w, err[0])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]
