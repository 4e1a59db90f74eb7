"""The one closed-loop engine: the fused numba loop, its runner, bounds, metrics and result."""
