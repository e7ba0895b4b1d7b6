import os

import jax
import pytest

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")
if os.environ.get("JFLEX_TEST_XLA_CACHE"):      # tests/_processes.py: a cache shared by repeated runs
    jax.config.update("jax_compilation_cache_dir", os.environ["JFLEX_TEST_XLA_CACHE"])
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)

import jflex  # noqa: E402


def _map_limit() -> int:
    try:
        with open("/proc/sys/vm/max_map_count") as f:
            return int(f.read())
    except (OSError, ValueError):       # not Linux: no such limit to keep away from
        return 0


def _mappings() -> int:
    with open("/proc/self/maps") as f:
        return sum(1 for _ in f)


# Every program XLA compiles for the CPU maps its code into memory (about three mappings), and a
# jit cache keeps it. An xdist worker that runs half the suite compiles thousands; past the kernel's
# limit of mappings a process has (vm.max_map_count, 65530 by default) the next compilation
# crashes with a segmentation fault (seen twice in test_sweep's redesign, about 850 tests into a
# worker, whose mappings had grown by ~2,000 a minute). So between tests, a worker past half the
# limit empties JAX's caches: its later programs compile again, to the same code.
MAP_LIMIT = _map_limit()


@pytest.fixture(autouse=True)
def _mappings_kept_below_the_limit():
    yield
    if MAP_LIMIT and _mappings() > MAP_LIMIT // 2:
        jax.clear_caches()


def pytest_configure(config):
    from _compile_profile import ENV, CompileProfile        # where the time goes, when asked

    if os.environ.get(ENV):
        config.pluginmanager.register(CompileProfile(os.environ[ENV]), "jflex_compile_profile")


@pytest.fixture
def cli_error(capsys):
    """Run ``jflex ARGV``; assert exit status 2 and exactly one line on stderr; return it."""
    from jflex.cli import main

    def run(argv):
        assert main(list(argv)) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1, err
        return err[0]

    return run


@pytest.fixture(scope="session")
def paper():
    """(cfg, plant, model, design) of the paper's defaults."""
    cfg = jflex.resolve_config()
    d = jflex.design_from_config(cfg)
    plant, model = d.plant, jflex.linearize_jit(d.plant)
    return cfg, plant, model, d


@pytest.fixture
def interrupted_and_resumed(tmp_path):
    """``run(tuner, at) -> (full, resumed)``: the tuner run whole, and run again with Ctrl-C
    after step ``at`` and then resumed, each in a checkpoint folder of its own."""

    def run(tuner, at: int):
        full = tuner.run(checkpoint=tmp_path / "whole", progress=False, evaluate_result=False)

        def interrupt(k, rec):
            if k == at:
                raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            tuner.run(checkpoint=tmp_path / "cut", progress=False, callback=interrupt, evaluate_result=False)
        return full, tuner.run(checkpoint=tmp_path / "cut", resume=True, progress=False, evaluate_result=False)

    return run
