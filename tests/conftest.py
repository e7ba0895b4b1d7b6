import os

import jax
import pytest

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")
if os.environ.get("JFLEX_TEST_XLA_CACHE"):      # tests/_processes.py: a cache shared by repeated runs
    jax.config.update("jax_compilation_cache_dir", os.environ["JFLEX_TEST_XLA_CACHE"])
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)

import jflex  # noqa: E402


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
