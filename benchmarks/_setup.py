"""What the benchmarks share: the batch of plants with their stiffnesses spread ±10 %, the
sharding that splits a batch over the host's devices, the vmapped forward rollout and the scalar
loss whose gradient they time. Written against jflex's public face, so that
`against_previous.py` builds the same programs from an earlier revision's package."""

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec


def sharding() -> NamedSharding:
    """A batch's leading axis split over every device."""
    return NamedSharding(Mesh(np.array(jax.devices()), ("b",)), PartitionSpec("b"))


def stiffness_batch(plant, batch: int, *, nominal_first: bool = False, shard: bool = True):
    """``batch`` copies of ``plant`` with each joint stiffness scaled by a uniform factor in
    [0.9, 1.1] (NumPy seed 0; with ``nominal_first`` sample 0 is ``plant`` itself), split over
    the devices where ``shard`` and the batch divides evenly."""
    scale = jnp.asarray(np.random.default_rng(0).uniform(0.9, 1.1, (batch, len(plant.joint_stiffness))))
    if nominal_first:
        scale = scale.at[0].set(1.0)
    plants = jax.vmap(lambda s: plant._replace(joint_stiffness=plant.joint_stiffness * s))(scale)
    if shard and batch % len(jax.devices()) == 0:
        plants = jax.device_put(plants, sharding())
    return plants


def forward_of(rollout, reference, options, *, t_final: float, dt: float, observer=True):
    """``forward(plants, design)``: the metrics of ``rollout`` (a revision's `jflex.rollout`) over
    a batch of plants."""
    def forward(plants, design):
        return jax.vmap(lambda p: rollout(p, design, reference, options, t_final=t_final, dt=dt,
                                          observer=observer)[0])(plants)
    return forward


def loss_of(forward):
    """``loss(plants, design)``: the batch mean of the angles' peaks plus 0.01 × the peak force,
    the scalar whose gradient the benchmarks time."""
    def loss(plants, design):
        m = forward(plants, design)
        return jnp.mean(jnp.sum(m.q_max[:, 1:], axis=1) + 0.01 * m.u_max)
    return loss
