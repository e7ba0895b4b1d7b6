"""benchmarks/suite_profile.py sums the compile profile's rows by test file."""

import json

from _benchmarks import benchmark

suite_profile = benchmark("suite_profile")

ROWS = [
    {"id": "tests/test_a.py::t1::setup", "wall": 1.0, suite_profile.COMPILE: 0.5},
    {"id": "tests/test_a.py::t1", "wall": 4.0, suite_profile.COMPILE: 2.0, suite_profile.TRACE[0]: 0.25,
     suite_profile.TRACE[1]: 0.5, suite_profile.MISS: 3, suite_profile.HIT: 1},
    {"id": "tests/test_b.py::t2[x]", "wall": 2.0, suite_profile.HIT: 2},
]


def test_rows_are_summed_by_file_and_setups_are_not_tests():
    files = suite_profile.by_file(ROWS)
    assert files["tests/test_a.py"] == {"wall": 5.0, "compile": 2.5, "trace": 0.75, "misses": 3, "hits": 1, "tests": 1}
    assert files["tests/test_b.py"] == {"wall": 2.0, "compile": 0.0, "trace": 0.0, "misses": 0, "hits": 2, "tests": 1}
    assert suite_profile.total(files) == {"wall": 7.0, "compile": 2.5, "trace": 0.75, "misses": 3, "hits": 3, "tests": 2}


def test_the_table_lists_the_slowest_first_and_the_sum(tmp_path, capsys):
    f = tmp_path / "p.1.json"
    f.write_text(json.dumps(ROWS))
    assert suite_profile.main([str(f), "--json", str(tmp_path / "sum.json")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines[1:]] == ["tests/test_a.py", "tests/test_b.py", "all"]
    assert json.loads((tmp_path / "sum.json").read_text())["all"]["wall"] == 7.0
