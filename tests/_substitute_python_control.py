"""A pytest plugin: python-control's own `lqr`, `dlqr`, `place`, `care`, `dare`,
`stability_margins`, `margin` and `disk_margins` replaced by `jflex.python_control`'s in every
namespace python-control's test files import them from, before those files are collected."""

import control
import control.margins
import control.mateqn
import control.matlab
import control.statefbk

import jflex.python_control as jpc

NAMES = ("lqr", "dlqr", "place", "care", "dare", "stability_margins", "margin", "disk_margins")
for _module in (control, control.statefbk, control.mateqn, control.margins, control.matlab):
    for _name in NAMES:
        if hasattr(_module, _name):
            setattr(_module, _name, getattr(jpc, _name))


def pytest_terminal_summary(terminalreporter):
    same = all(getattr(m, n) is getattr(jpc, n) for m in (control, control.statefbk, control.mateqn,
                                                         control.margins, control.matlab)
               for n in NAMES if hasattr(m, n))
    terminalreporter.write_line(f"python-control {control.__version__}: {', '.join(NAMES)} "
                                f"{'are' if same else 'are NOT'} jflex.python_control's")
