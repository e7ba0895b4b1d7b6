"""Plumbing that `tuning`, the benchmarks and plug-ins share with jflex's commands: files written
atomically, checkpoint folders and their checksummed files, the time and memory budget, the
progress bar; and the pieces the benchmarks take apart: the sweep's stages (``sweep``), the
rollout's parts, the host devices, the beam and the independent SciPy integration. No promise of
stability: these may change with any release (equinox's ``internal`` is the model)."""

from .runs import _sweep as sweep

from .io._atomic import atomic_file as atomic_file
from .io._atomic import write_json as write_json
from .io._atomic import write_text_atomic as write_text_atomic
from .io._budget import check_budget as check_budget
from .io._budget import estimate as estimate_budget
from .io._checkpoint_files import fingerprint as fingerprint
from .io._checkpoint_files import folder_lock as folder_lock
from .io._checkpoint_files import interrupted as interrupted
from .io._checkpoint_files import load_checked as load_checked
from .io._checkpoint_files import run_identity as run_identity
from .io._checkpoint_files import save_checked as save_checked
from .io._progress import progress as progress
from .plant._beam import beam_plant as beam_plant
from .plant._beam import clamped_free_frequencies as clamped_free_frequencies
from .plant._beam import natural_modes as natural_modes
from .runs._devices import use_host_devices as use_host_devices
from .synthesis._discrete_design import checked_discrete_law as checked_discrete_law
from .synthesis._discrete_design import sampled_modes as sampled_modes
from .simulation._impulses import block_inputs as block_inputs
from .simulation._integrator import StepInputs as StepInputs
from .numerics._linalg import matvec as matvec
from .numerics._loop_algebra import held_exponential_np as held_exponential_np
from .simulation._rollout import only_metrics as only_metrics
from .simulation._rollout import parts as rollout_parts
from .simulation._rollout import run as run_parts
from .simulation._rollout import step_of as step_of
from .simulation._scan_parts import checkpoint_block as checkpoint_block
from .simulation._scipy_reference import reference_rollout as reference_rollout

__all__ = [
    "atomic_file", "beam_plant", "block_inputs", "check_budget", "checked_discrete_law", "checkpoint_block",
    "clamped_free_frequencies", "estimate_budget", "fingerprint", "folder_lock", "held_exponential_np", "interrupted", "load_checked",
    "matvec", "natural_modes", "only_metrics", "progress", "reference_rollout", "rollout_parts", "run_identity",
    "run_parts", "sampled_modes", "save_checked", "step_of", "StepInputs", "sweep", "use_host_devices",
    "write_json", "write_text_atomic",
]
