"""python-control's design and analysis functions, as drop-ins on jflex's solvers.

``lqr``, ``dlqr``, ``place``, ``care``, ``dare``, ``stability_margins``, ``margin`` and
``disk_margins`` take python-control's arguments (system objects or matrices, ``method``,
``integral_action``, ``returnall``, ``S``, ``E``, ``stabilizing``, TransferFunction, FRD and
discrete systems), return what it returns and raise its exception classes
(``ControlDimension``, ``ControlArgument``, ...). The Riccati-based functions and single-input
``place`` are differentiable under ``jax.grad`` when their inputs are arrays; each docstring
says what is not. Every result computed on arrays is checked before it is returned.

    import jflex.python_control as ct
    K, S, E = ct.lqr(sys, Q, R)
"""

from ._margins import closed_loop as closed_loop
from ._margins import disk_margins as disk_margins
from ._margins import margin as margin
from ._margins import stability_margins as stability_margins
from ._place import place as place
from ._riccati import care as care
from ._riccati import dare as dare
from ._riccati import dlqr as dlqr
from ._riccati import lqr as lqr

__all__ = ["lqr", "dlqr", "place", "care", "dare", "stability_margins", "margin", "disk_margins", "closed_loop"]
