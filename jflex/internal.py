"""Plumbing that `tuning`, the benchmarks and plug-ins share with jflex's commands: files written
atomically, checkpoint folders and their checksummed files, the time and memory budget, the
progress bar. No promise of stability: these may change with any release (equinox's
``internal`` is the model)."""

from ._atomic import atomic_file as atomic_file
from ._atomic import write_json as write_json
from ._atomic import write_text_atomic as write_text_atomic
from ._budget import check_budget as check_budget
from ._budget import estimate as estimate_budget
from ._checkpoint_files import fingerprint as fingerprint
from ._checkpoint_files import folder_lock as folder_lock
from ._checkpoint_files import interrupted as interrupted
from ._checkpoint_files import load_checked as load_checked
from ._checkpoint_files import run_identity as run_identity
from ._checkpoint_files import save_checked as save_checked
from ._progress import progress as progress

__all__ = [
    "atomic_file", "check_budget", "estimate_budget", "fingerprint", "folder_lock", "interrupted",
    "load_checked", "progress", "run_identity", "save_checked", "write_json", "write_text_atomic",
]
