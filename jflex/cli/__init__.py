"""The ``jflex`` command line: one module a command, each registered under the entry-point
group ``jflex.commands`` and discovered at start, so a package on top adds commands of its own
(``tuning`` adds ``tune``) without jflex importing it."""

from ._io import Command as Command
from ._io import add_common_arguments as add_common_arguments
from ._io import count_int as count_int
from ._io import positive_int as positive_int
from ._io import seed_int as seed_int
from ._io import save_json as save_json
from ._main import build_parser as build_parser
from ._paths import check_not_inputs as check_not_inputs
from ._paths import validation_plot_path as validation_plot_path
from ._main import entry as entry
from ._main import main as main
