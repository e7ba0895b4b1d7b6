"""Numerics every layer shares: small dense linear algebra and sin/cos in plain array ops
(`_linalg`, `_trig`), and the loop algebra written once (`_loop_algebra`: the held exponential
and its NumPy twin, the ZOH observer, the held plant, the observer-based digital loop)."""
