import jax
import pytest

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

import jflex  # noqa: E402


@pytest.fixture(scope="session")
def paper():
    """(cfg, plant, model, design) of the paper's defaults."""
    cfg = jflex.resolve_config()
    plant, model, d = jflex.design_from_config(cfg)
    return cfg, plant, model, d
