"""What the benchmarks take apart in `tuning`: the output-error fit's module (``output_error``,
whose Jacobian evaluation a benchmark counts and times). No promise of stability (as
`jflex.internal`)."""

from . import _output_error as output_error

__all__ = ["output_error"]
