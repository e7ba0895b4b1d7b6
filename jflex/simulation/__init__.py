"""Simulation of the closed loop: the reference (`_reference`) and its impulses (`_impulses`), the
hybrid controller and its friction compensation (`_controller`, `_compensation`), the loop as the
integrator's term (`_closed_loop`, `_integrator`), the metrics and their accumulators
(`_peaks`, `_accumulators`, `_metrics`), the options (`_options`), the continuous and sampled
rollouts (`_scan_parts`, `_rollout`, `_sampled_rollout`) and the SciPy reference
(`_scipy_reference`)."""
