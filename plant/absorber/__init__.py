"""Gear pair with a radially sliding internal-resonance absorber (Jin, Bian, Tian, Gao, Machines 2022,
10, 269), following docs/absorber.rst (the corrected forms where the paper's printed equations are wrong).

Two models:

* ``eq2`` (default): the consistent Lagrangian Eq. (2), 3 DOF [θp, θg, x], free pinion driven by a
  torque (or a prescribed pinion angle), absorber free or locked at x ≡ 0 ("without absorber").
* ``paper``: the paper's reduced Eqs. (12)-(13) (prescribed pinion kinematics θg' = Ω + y2'/Mbar).

Mesh force (sign convention): F = km(t) (delta − e(t)) + cm (delta' − e'(t)) along the line of
action, delta = Rp θp − Rg θg, km = k0 + k1 cos(ωm t), e = e0 + e1 sin(ωm t). A positive e reduces
the compression (delta = e is force-free).

Units: SI throughout (kg, m, s, N, rad, rad/s). Slow-flow quantities are nondimensional
(τ = ω1 t, T1 = ε τ, x̂ = x/r) and say so.

Modules: :mod:`~plant.absorber.params` (AbsorberParams), :mod:`~plant.absorber.design` (modal and
design constants), :mod:`~plant.absorber.sim` (state, invariants, linearisation, simulate) and
:mod:`~plant.absorber.slowflow` (slow flow); the numba kernels are in ``plant._absorber_kernels``, their
plain-Python twins in :mod:`avc.reference`.
"""
from __future__ import annotations

from plant.absorber.design import (c_for_xi2, linear_frequencies, modal_constants, omega1_rad_s,
                                   slowflow_pq, static_offsets, tuned_k_n_per_m)
from plant.absorber.params import MODELS, AbsorberParams
from plant.absorber.sim import (STATE_NAMES, SimResult, angular_momentum, convergence_ratio, energy,
                                initial_state, linearised_eigenvalues, param_vector, simulate, step_size)
from plant.absorber.slowflow import (bandwidth, bandwidth_from_samples, decay_rate, delta_a1_closed,
                                     delta_a1_numeric, optimal_xi2, slowflow_closed, slowflow_integrate,
                                     slowflow_matrix)

__all__ = ["AbsorberParams", "MODELS", "STATE_NAMES", "SimResult", "angular_momentum", "bandwidth",
           "bandwidth_from_samples", "c_for_xi2", "convergence_ratio", "decay_rate", "delta_a1_closed",
           "delta_a1_numeric", "energy", "initial_state", "linear_frequencies",
           "linearised_eigenvalues", "modal_constants", "omega1_rad_s", "optimal_xi2", "param_vector",
           "simulate", "slowflow_closed",
           "slowflow_integrate", "slowflow_matrix", "slowflow_pq", "static_offsets", "step_size",
           "tuned_k_n_per_m"]
