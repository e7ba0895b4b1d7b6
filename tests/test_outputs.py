"""What a written file and an error look like from outside: permissions from the umask, symlinks
followed and kept, and tracebacks only when JFLEX_DEBUG asks for them."""

import os
import stat

import pytest

import jflex
from jflex.cli import main


@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    yield
    os.umask(old)


def test_a_written_file_has_the_permissions_the_umask_gives(tmp_path, umask_027):
    path = tmp_path / "out.json"
    jflex.internal.write_json(path, {"a": 1})
    assert stat.S_IMODE(path.stat().st_mode) == 0o640             # 0666 & ~027, not mkstemp's 0600


def test_a_symlink_is_followed_and_kept(tmp_path):
    target = tmp_path / "real.toml"
    target.write_text("old")
    link = tmp_path / "link.toml"
    link.symlink_to(target)
    jflex.internal.write_text_atomic(link, "new")
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text() == "new"


@pytest.mark.parametrize("value, traceback", [("0", False), ("", False), ("no", False), ("1", True), ("TRUE", True)])
def test_only_jflex_debug_1_or_true_shows_the_traceback(monkeypatch, capsys, value, traceback):
    monkeypatch.setenv("JFLEX_DEBUG", value)
    argv = ["modes", "--set", "plant.gravity=-1"]
    if traceback:
        with pytest.raises(ValueError, match="gravity"):
            main(argv)
    else:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("jflex: error:") and "gravity" in err and err.count("\n") == 1
