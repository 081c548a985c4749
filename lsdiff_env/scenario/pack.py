"""A drawn :class:`~lsdiff_env.scenario.draw.Scenario` packed into the compiled step's arrays.

:func:`pack_scenario` writes one lane's centreline table (positions, curvature and the
driver's target speed, :mod:`lsdiff_env.scenario.track`) and its whole scenario row ``Q``
(:data:`~lsdiff_env.scenario.driver.SCENARIO_ROW`): every scenario column by name, then the
driver's parameters.  Nothing outside this module fills a column of ``Q``.
"""

from __future__ import annotations

import numpy as np

from ..vehicle.params import G_ACC
from .draw import Scenario
from .driver import SCENARIO_NAMES, fill_speed_profile, write_driver_row
from .track import build_centreline


def scenario_columns(sc: Scenario) -> dict[str, float]:
    """The scenario columns of ``Q`` (:data:`SCENARIO_NAMES`) of ``sc``, by name."""
    params = sc.config.vehicle_params()
    geom = sc.geometry
    st = geom.stations()
    a = params.aero
    patch_mu, patch_at, patch_length = sc.patch
    return {
        "direction": geom.final_direction,
        "s0": st["s0"], "s1": st["s1"], "s_apex": st["s_apex"], "s2": st["s2"],
        "s3": st["s3"], "s_exit": st["s_exit"],
        "half_width": geom.half_width, "mu": sc.mu, "mu_eff": sc.mu_eff,
        "qz_per_mass": a.half_rho_s * a.cz / params.chassis.m,
        "entry_speed": sc.entry_speed, "apex_speed": sc.v_apex, "grip_speed": sc.v_grip,
        "split_mu": sc.split_mu, "radius": geom.radius,
        "patch_mu": patch_mu, "patch_start": st["s_apex"] + patch_at,
        "patch_end": st["s_apex"] + patch_at + patch_length,
    }


def pack_scenario(sc: Scenario, table: np.ndarray, q: np.ndarray) -> int:
    """Write ``sc``'s centreline into ``table`` (at least ``sc.geometry.n_points()`` rows)
    and its scenario row into ``q`` (every column); return the table's length in rows."""
    geom = sc.geometry
    n_pts = geom.n_points()
    if n_pts > table.shape[0]:
        raise ValueError(f"the centreline table has {table.shape[0]} rows: this scenario "
                         f"needs {n_pts}")
    st = geom.stations()
    k0 = geom.direction / geom.radius
    if geom.is_chicane:
        build_centreline(table, n_pts, st["s0"], *geom.lengths(1), k0, st["s_second"],
                         *geom.lengths(2), -geom.direction / geom.second_radius)
    else:
        build_centreline(table, n_pts, st["s0"], *geom.lengths(1), k0)
    columns = scenario_columns(sc)
    fill_speed_profile(table, n_pts, sc.mu_eff, columns["qz_per_mass"], G_ACC,
                       sc.aggressiveness, sc.driver.brake_share, sc.entry_speed,
                       st["s_apex"])
    assert tuple(columns) == SCENARIO_NAMES, "scenario_columns must name every column"
    q[:] = 0.0
    for k, name in enumerate(SCENARIO_NAMES):
        q[k] = columns[name]
    write_driver_row(q, sc.driver)
    return n_pts
