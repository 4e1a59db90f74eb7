"""controllers: adaptive algorithms (FxLMS and friends) as numba kernels; imports neither plant nor avc."""
