"""jflex: differentiable simulation, design and tuning of flexible manipulators in JAX.

Design math runs in float64: importing jflex enables ``jax_enable_x64``.
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from . import shaping as shaping
from ._atomic import atomic_file as atomic_file
from ._atomic import write_json as write_json
from ._atomic import write_text_atomic as write_text_atomic
from ._budget import MAX_STEPS as MAX_STEPS
from ._budget import check_budget as check_budget
from ._budget import estimate as estimate_budget  # noqa: F401  (public: jflex.estimate_budget)
from ._cases import CASES as CASES
from ._checkpoint_files import folder_lock as folder_lock
from ._checkpoint_files import interrupted as interrupted
from ._checkpoint_files import load_checked as load_checked
from ._checkpoint_files import run_identity as run_identity
from ._checkpoint_files import save_checked as save_checked
from ._cases import PAD_IMPULSES as PAD_IMPULSES
from ._cases import TUNED as TUNED
from ._cases import Case as Case
from ._cases import case_inputs as case_inputs
from ._cases import padded as padded
from ._cases import parse_case as parse_case
from ._cases import shaper_from_file as shaper_from_file
from ._config import DEFAULTS as DEFAULTS
from ._config import config_defaults as config_defaults
from ._config import observer_poles as observer_poles
from ._config import plant_from_config as plant_from_config
from ._config import sensors_from_config as sensors_from_config
from ._config import resolve_config as resolve_config
from ._config import to_toml as to_toml
from ._controller import closed_loop_linear as closed_loop_linear
from ._design import Design as Design
from ._design import closed_loop_matrix as closed_loop_matrix
from ._design import closed_loop_modes as closed_loop_modes
from ._design import design as design
from ._design import mode_shaper as mode_shaper
from ._design import mode_shapers as mode_shapers
from ._experiment import Experiment as Experiment
from ._experiment import design_from_config as design_from_config
from ._experiment import experiment as experiment
from ._experiment import simulate as simulate
from ._experiment import simulate_jit as simulate_jit
from ._linear import LinearModel as LinearModel
from ._linear import check_stabilisable as check_stabilisable
from ._linear import ctrb as ctrb
from ._linear import damp as damp
from ._linear import linearize as linearize
from ._linear import linearize_jit as linearize_jit
from ._linear import matrix_rank as matrix_rank
from ._linear import obsv as obsv
from ._linear import oscillatory_modes as oscillatory_modes
from ._linear import to_statespace as to_statespace
from ._dlqr import dare as dare
from ._dlqr import dare_check as dare_check
from ._dlqr import dlqr as dlqr
from ._dlqr import dlqr_gain as dlqr_gain
from ._lqr import LqrError as LqrError
from ._lqr import care as care
from ._lqr import lqr as lqr
from ._lqr import lqr_gain as lqr_gain
from ._lqr import riccati_check as riccati_check
from ._lqr import solve_continuous_lyapunov as solve_continuous_lyapunov
from ._margins import controller_statespace as controller_statespace
from ._margins import loop_transfer as loop_transfer
from ._margins import margins as margins
from ._margins import stability_margins as stability_margins
from ._metrics import Metrics as Metrics
from ._metrics import metric_arrays as metric_arrays
from ._metrics import metric_names as metric_names
from ._metrics import summary as summary
from ._metrics import table4 as table4
from ._metrics import table4_names as table4_names
from ._observer import Observer as Observer
from ._observer import reduced_order_observer as reduced_order_observer
from ._options import SimOptions as SimOptions
from ._options import default_options as default_options
from ._options import options_from_config as options_from_config
from ._excitation import SIGNALS as EXCITATION_SIGNALS  # noqa: F401  (public: jflex.EXCITATION_SIGNALS)
from ._excitation import excitation as excitation
from ._excitation import parse_band as parse_band
from ._forced import PD as PD
from ._identified import Identified as Identified
from ._identified import check_against as check_identified  # noqa: F401  (public: jflex.check_identified)
from ._identified import draw_identified as draw_identified
from ._identified import identified_distribution as identified_distribution
from ._forced import forced_rollout as forced_rollout
from ._forced import forced_rollout_jit as forced_rollout_jit
from ._forced import pd_rollout as pd_rollout
from ._forced import pd_rollout_jit as pd_rollout_jit
from ._place import place as place
from ._records import Record as Record
from ._records import check_records as check_records
from ._records import output_names as output_names
from ._records import parse_columns as parse_columns
from ._records import read_record as read_record
from ._records import write_record as write_record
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
from ._plant import with_terms as with_terms
from ._plant import OPTIONAL_TERMS as OPTIONAL_TERMS
from ._progress import fingerprint as fingerprint
from ._progress import progress as progress
from ._reference import Reference as Reference
from ._reference import min_jerk_reference as min_jerk_reference
from ._reference import step_reference as step_reference
from ._report import design_report as design_report
from ._rollout import Trajectory as Trajectory
from ._sampling import Sampling as Sampling
from ._sampling import instability as sampling_instability  # noqa: F401  (public: jflex.sampling_instability)
from ._sampling import sampled_closed_loop as sampled_closed_loop
from ._sampling import sampled_radius as sampled_radius
from ._sampling import sampling as sampling
from ._sampling import sampling_from_config as sampling_from_config
from ._rollout import rollout as rollout
from ._rollout import rollout_jit as rollout_jit
from .shaping import Shaper as Shaper
from .shaping import convolve as convolve
from .shaping import residual_vibration as residual_vibration
from .shaping import shaped_step as shaped_step
from .shaping import zv as zv
from .shaping import zvd as zvd
from .shaping import zvd_family as zvd_family
from .shaping import zvdd as zvdd
