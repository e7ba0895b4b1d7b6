"""Runs beyond one rollout: sweeps (`_sweep`), over several processes and devices
(`_distributed`, `_devices`), the step-size guard (`_step_guard`) and the command line's
compilation cache (`_compile_cache`)."""
