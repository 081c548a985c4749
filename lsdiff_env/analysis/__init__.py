"""Steady-state handling analysis of thesis chapters 1-3: handling diagrams, handling
surfaces H(ay, s), A(u, delta), Y(u, delta) and understeer gradients.

Physics only (numpy, scipy, numba); plots live in :mod:`lsdiff_env.analysis.plots`
(matplotlib, imported on demand) and the ``lsdiff-handling`` CLI in
:mod:`lsdiff_env.analysis.cli`.
"""

from .handling import (
    MANOEUVRES,
    HandlingCurve,
    HandlingSurface,
    SolvedGrid,
    UVSurfaces,
    handling_curve,
    handling_surface,
    handling_surfaces_uv,
    local_slope,
    understeer_gradient,
    w_from_manoeuvres,
)
from .steady_state import REASONS, SteadyStateSolver, linear_coefficients, steady_state

__all__ = [
    "MANOEUVRES", "REASONS", "HandlingCurve", "HandlingSurface", "SolvedGrid", "SteadyStateSolver",
    "UVSurfaces", "handling_curve", "handling_surface", "handling_surfaces_uv", "local_slope",
    "linear_coefficients", "steady_state", "understeer_gradient", "w_from_manoeuvres",
]
