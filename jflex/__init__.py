"""jflex: differentiable simulation, design and tuning of flexible manipulators in JAX.

Design math runs in float64: importing jflex enables ``jax_enable_x64``. The names below are the
public face, grouped by purpose; `jflex.internal` holds the plumbing that `tuning`, the benchmarks
and plug-ins share with the commands (files, checkpoints, budgets, progress), without a promise of
stability.
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from . import internal as internal
from . import shaping as shaping
from ._version import __version__ as __version__

# the plant and its linear model
from .plant._linear import check_stabilisable as check_stabilisable
from .plant._linear import ctrb as ctrb
from .plant._linear import damp as damp
from .plant._linear import linearize as linearize
from .plant._linear import linearize_jit as linearize_jit
from .plant._linear import LinearModel as LinearModel
from .plant._linear import matrix_rank as matrix_rank
from .plant._linear import obsv as obsv
from .plant._linear import oscillatory_modes as oscillatory_modes
from .plant._linear import to_statespace as to_statespace
from .plant._plant import bias_forces as bias_forces
from .plant._plant import coriolis as coriolis
from .plant._plant import energy as energy
from .plant._plant import forward_dynamics as forward_dynamics
from .plant._plant import gravity_forces as gravity_forces
from .plant._plant import inverse_dynamics as inverse_dynamics
from .plant._plant import make_plant as make_plant
from .plant._plant import mass_matrix as mass_matrix
from .plant._plant import OPTIONAL_TERMS as OPTIONAL_TERMS
from .plant._plant import Plant as Plant
from .plant._plant import stiffness_matrix as stiffness_matrix
from .plant._plant import with_terms as with_terms

# synthesis: LQR, placement, the observer, the design, margins
from .synthesis._design import closed_loop_matrix as closed_loop_matrix
from .synthesis._design import closed_loop_modes as closed_loop_modes
from .synthesis._design import Design as Design
from .synthesis._design import design as design
from .synthesis._design import mode_shaper as mode_shaper
from .synthesis._design import mode_shapers as mode_shapers
from .synthesis._dlqr import dare as dare
from .synthesis._dlqr import dare_check as dare_check
from .synthesis._dlqr import dlqr as dlqr
from .synthesis._dlqr import dlqr_gain as dlqr_gain
from .synthesis._lqr import care as care
from .synthesis._lqr import lqr as lqr
from .synthesis._lqr import lqr_gain as lqr_gain
from .synthesis._lqr import LqrError as LqrError
from .synthesis._lqr import riccati_check as riccati_check
from .synthesis._lqr import solve_continuous_lyapunov as solve_continuous_lyapunov
from .synthesis._margins import controller_statespace as controller_statespace
from .synthesis._margins import loop_transfer as loop_transfer
from .synthesis._margins import margins as margins
from .synthesis._margins import sampled_loop_transfer as sampled_loop_transfer
from .synthesis._margins import sampled_margins as sampled_margins
from .synthesis._margins import stability_margins as stability_margins
from .synthesis._observer import Observer as Observer
from .synthesis._observer import reduced_order_observer as reduced_order_observer
from .synthesis._place import place as place

# simulation: references, the controller, rollouts, the digital controller, metrics
from .io._budget import MAX_STEPS as MAX_STEPS
from .configuration._cases import Case as Case
from .configuration._cases import case_inputs as case_inputs
from .configuration._cases import CASES as CASES
from .configuration._cases import PAD_IMPULSES as PAD_IMPULSES
from .configuration._cases import padded as padded
from .configuration._cases import parse_case as parse_case
from .configuration._cases import shaper_from_file as shaper_from_file
from .configuration._cases import TUNED as TUNED
from .simulation._compensation import Compensation as Compensation
from .simulation._compensation import compensation as compensation
from .simulation._compensation import nominal_velocity as nominal_velocity
from .simulation._controller import closed_loop_linear as closed_loop_linear
from .configuration._experiment import design_from_config as design_from_config
from .configuration._experiment import Experiment as Experiment
from .configuration._experiment import experiment as experiment
from .configuration._experiment import simulate as simulate
from .configuration._experiment import simulate_jit as simulate_jit
from .simulation._metrics import metric_arrays as metric_arrays
from .simulation._metrics import metric_names as metric_names
from .simulation._metrics import Metrics as Metrics
from .simulation._metrics import summary as summary
from .simulation._metrics import table4 as table4
from .simulation._metrics import table4_names as table4_names
from .configuration._simulation_section import default_options as default_options
from .configuration._simulation_section import options_from_config as options_from_config
from .simulation._options import SimOptions as SimOptions
from .simulation._reference import min_jerk_reference as min_jerk_reference
from .simulation._reference import Reference as Reference
from .simulation._reference import step_reference as step_reference
from .simulation._rollout import rollout as rollout
from .simulation._rollout import rollout_jit as rollout_jit
from .simulation._rollout import Trajectory as Trajectory
from .synthesis._sampling import instability as sampling_instability  # noqa: F401  (public: jflex.sampling_instability)
from .synthesis._sampling import sampled_closed_loop as sampled_closed_loop
from .synthesis._sampling import sampled_radius as sampled_radius
from .synthesis._sampling import Sampling as Sampling
from .synthesis._sampling import sampling as sampling

# configuration
from .configuration._config import config_defaults as config_defaults
from .configuration._config import config_with as config_with
from .configuration._config import DEFAULTS as DEFAULTS
from .configuration._config import integral_band as integral_band
from .configuration._config import integral_weight as integral_weight
from .configuration._config import observer_poles as observer_poles
from .configuration._config import plant_from_config as plant_from_config
from .configuration._config import resolve_config as resolve_config
from .configuration._config import sensors_from_config as sensors_from_config
from .configuration._config import shaper_from_config as shaper_from_config
from .configuration._config import to_toml as to_toml
from .configuration._controller_section import compensation_from_config as compensation_from_config
from .configuration._controller_section import sampling_from_config as sampling_from_config
from .configuration._sections import as_config as as_config
from .configuration._sections import Config as Config

# identification data: excitation, records, the forced rollout, identified distributions
from .identification._excitation import excitation as excitation
from .identification._excitation import parse_band as parse_band
from .identification._excitation import SIGNALS as EXCITATION_SIGNALS  # noqa: F401  (public: jflex.EXCITATION_SIGNALS)
from .identification._forced import forced_rollout as forced_rollout
from .identification._forced import forced_rollout_jit as forced_rollout_jit
from .identification._forced import hold_substeps as hold_substeps
from .identification._forced import PD as PD
from .identification._forced import pd_rollout as pd_rollout
from .identification._forced import pd_rollout_jit as pd_rollout_jit
from .identification._identified import check_against as check_identified  # noqa: F401  (public: jflex.check_identified)
from .identification._identified import draw_identified as draw_identified
from .identification._identified import Identified as Identified
from .identification._identified import identified_distribution as identified_distribution
from .identification._records import check_records as check_records
from .identification._records import output_names as output_names
from .identification._records import parse_columns as parse_columns
from .identification._records import read_record as read_record
from .identification._records import Record as Record
from .identification._records import write_record as write_record

# input shaping (jflex.shaping holds every shaper)
from .shaping import convolve as convolve
from .shaping import residual_vibration as residual_vibration
from .shaping import shaped_step as shaped_step
from .shaping import Shaper as Shaper
from .shaping import zv as zv
from .shaping import zvd as zvd
from .shaping import zvd_family as zvd_family
from .shaping import zvdd as zvdd

# reports
from .report._report import design_report as design_report

__all__ = [
    "__version__", "as_config", "bias_forces", "care", "Case", "case_inputs", "CASES", "check_identified", "check_records",
    "check_stabilisable", "closed_loop_linear", "closed_loop_matrix", "closed_loop_modes", "compensation",
    "Compensation", "compensation_from_config", "Config", "config_defaults", "config_with", "controller_statespace", "convolve", "coriolis", "ctrb", "damp",
    "dare", "dare_check", "default_options", "DEFAULTS", "Design", "design", "design_from_config",
    "design_report", "dlqr", "dlqr_gain", "draw_identified", "energy", "excitation", "EXCITATION_SIGNALS",
    "Experiment", "experiment", "forced_rollout", "forced_rollout_jit", "forward_dynamics", "gravity_forces",
    "hold_substeps", "Identified", "identified_distribution", "integral_band", "integral_weight", "internal",
    "inverse_dynamics", "linearize", "linearize_jit", "LinearModel", "loop_transfer", "lqr", "lqr_gain",
    "LqrError", "make_plant", "margins", "mass_matrix", "matrix_rank", "MAX_STEPS", "metric_arrays",
    "metric_names", "Metrics", "min_jerk_reference", "mode_shaper", "mode_shapers", "nominal_velocity",
    "Observer", "observer_poles", "obsv", "OPTIONAL_TERMS", "options_from_config", "oscillatory_modes",
    "output_names", "PAD_IMPULSES", "padded", "parse_band", "parse_case", "parse_columns", "PD", "pd_rollout",
    "pd_rollout_jit", "place", "Plant", "plant_from_config", "read_record", "Record",
    "reduced_order_observer", "Reference", "residual_vibration", "resolve_config", "riccati_check", "rollout",
    "rollout_jit", "sampled_closed_loop", "sampled_loop_transfer", "sampled_margins", "sampled_radius",
    "Sampling", "sampling", "sampling_from_config", "sampling_instability", "sensors_from_config",
    "shaped_step", "Shaper", "shaper_from_config", "shaper_from_file", "shaping", "SimOptions", "simulate",
    "simulate_jit", "solve_continuous_lyapunov", "stability_margins", "step_reference", "stiffness_matrix",
    "summary", "table4", "table4_names", "to_statespace", "to_toml", "Trajectory", "TUNED", "with_terms",
    "write_record", "zv", "zvd", "zvd_family", "zvdd",
]
