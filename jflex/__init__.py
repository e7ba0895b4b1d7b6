"""jflex: differentiable simulation, design and tuning of flexible manipulators in JAX.

Design math runs in float64: importing jflex enables ``jax_enable_x64``.
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from ._config import DEFAULTS as DEFAULTS
from ._config import plant_from_config as plant_from_config
from ._config import resolve_config as resolve_config
from ._design import Design as Design
from ._design import check_stabilisable as check_stabilisable
from ._design import closed_loop_modes as closed_loop_modes
from ._design import design as design
from ._design import design_from_config as design_from_config
from ._design import mode_shapers as mode_shapers
from ._design import multi_mode_shaper as multi_mode_shaper
from ._design import traced_mode_shaper as traced_mode_shaper
from ._design import traced_modes as traced_modes
from ._linear import LinearModel as LinearModel
from ._linear import ctrb as ctrb
from ._linear import damp as damp
from ._linear import linearize as linearize
from ._linear import matrix_rank as matrix_rank
from ._linear import obsv as obsv
from ._linear import oscillatory_modes as oscillatory_modes
from ._linear import to_statespace as to_statespace
from ._lqr import care as care
from ._lqr import lqr as lqr
from ._lqr import lqr_gain as lqr_gain
from ._lqr import solve_continuous_lyapunov as solve_continuous_lyapunov
from ._observer import Observer as Observer
from ._observer import reduced_order_observer as reduced_order_observer
from ._place import place as place
from ._plant import Plant as Plant
from ._plant import bias_forces as bias_forces
from ._plant import coriolis as coriolis
from ._plant import energy as energy
from ._plant import forward_dynamics as forward_dynamics
from ._plant import gravity_forces as gravity_forces
from ._plant import inverse_dynamics as inverse_dynamics
from ._plant import make_plant as make_plant
from ._plant import mass_matrix as mass_matrix
from ._plant import stiffness_matrix as stiffness_matrix
from ._shaping import Shaper as Shaper
from ._shaping import convolve as convolve
from ._shaping import residual_vibration as residual_vibration
from ._shaping import shaped_step as shaped_step
from ._shaping import zv as zv
from ._shaping import zvd as zvd
from ._shaping import zvd_family as zvd_family
from ._shaping import zvdd as zvdd
from ._closed_loop import CASES as CASES
from ._closed_loop import run_case as run_case
from ._metrics import Metrics as Metrics
from ._metrics import summary as summary
from ._metrics import table4 as table4
from ._reference import Reference as Reference
from ._reference import min_jerk_reference as min_jerk_reference
from ._reference import step_reference as step_reference
from ._simulate import SimOptions as SimOptions
from ._simulate import Trajectory as Trajectory
from ._simulate import default_options as default_options
from ._simulate import rollout as rollout
from ._simulate import rollout_jit as rollout_jit
