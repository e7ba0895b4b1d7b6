"""python-control's own tests of lqr, dlqr, place, care, dare and the margins, run with
`jflex.python_control`'s functions in place of python-control's (tests/_substitute_python_control.py
does the substitution before the files are collected). Every test must pass or skip, the skips
being python-control's own (slycot not installed)."""

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import control

TESTS = Path(control.__file__).parent / "tests"
MATLAB = ["testMargin", "testPlace", "testLQR", "testCombi01"]


def _run(tmp_path, targets):
    junit = tmp_path / "junit.xml"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]),
               JAX_PLATFORMS="cpu", MPLBACKEND="Agg")
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "_substitute_python_control", "-p", "no:cacheprovider",
           "-o", "addopts=", "--rootdir", str(TESTS), f"--junitxml={junit}", *targets]
    proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert junit.exists(), proc.stdout[-3000:] + proc.stderr[-3000:]
    cases = ET.parse(junit).getroot().iter("testcase")
    out = {}
    for c in cases:
        kinds = {child.tag for child in c}
        out[f"{c.get('classname')}::{c.get('name')}"] = ("failed" if kinds & {"failure", "error"} else
                                                        "skipped" if "skipped" in kinds else "passed")
    assert "are jflex.python_control's" in proc.stdout, "the substitution did not hold:\n" + proc.stdout[-2000:]
    return out, proc.stdout


def test_python_controls_own_tests_pass_with_jflex_substituted(tmp_path):
    targets = [str(TESTS / f) for f in ("statefbk_test.py", "mateqn_test.py", "margin_test.py")]
    targets += [f"{TESTS / 'matlab_test.py'}::TestMatlab::{name}" for name in MATLAB]
    results, stdout = _run(tmp_path, targets)
    failed = sorted(k for k, v in results.items() if v == "failed")
    assert not failed, f"{len(failed)} of {len(results)} failed: {failed}\n{stdout[-4000:]}"
    assert sum(v == "passed" for v in results.values()) >= 140, results
