"""Tolerances shared by tests, each with the reason for its size."""

# A batched (vmapped or sharded) rollout and a single one are compiled into different programs:
# XLA vectorises, fuses and contracts products into FMAs differently, so each step rounds
# differently in the last bit (about 1e-16). Over a rollout of 10^2 … 10^4 steps of a stable
# loop that stays below steps × ε, and a value read off a slowly decaying envelope (t_s, a peak
# near a flat maximum) can amplify it: 1.2e-12 and 3e-12 relative have been seen. 1e-10 allows
# that with a margin and still fails any change of the plant, the controller or the integrator,
# which move these values by 1e-6 and more.
BATCHED_RTOL = 1e-10
