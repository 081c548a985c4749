"""Corner geometry and the path frame: entry straight, clothoid-arc-clothoid, exit straight.

The corner is a left or right turn of radius ``R`` (m) and turn angle ``theta`` (rad) built
from a clothoid (curvature rising linearly from 0 to 1/R over ``Lc``), a circular arc and a
mirror clothoid, between an entry straight and an exit straight.  An exit line crosses the
road ``exit_distance`` m after the end of the corner.  Stations along the centreline:

    0 ── s0 (corner start) ── s1 (arc start) ── s_apex (middle of the arc) ── s2 (arc end)
      ── s3 (corner end) ── s_exit (exit line) ── s_end

The centreline is tabulated every :data:`DS` m in a float64 table (columns
:data:`ROAD_ROW`): x, y (m, global frame: start at the origin heading along +x), heading
(rad), curvature (1/m, + = left) and the driver's target speed (m/s, filled by
:mod:`lsdiff_env.scenario.driver`).
Between table points the centreline is the straight chord (error DS^2 / (8 R), 2 mm at
R = 15 m).  The compiled :func:`path_frame` projects a car onto it: station s, lateral
offset (m, + = left of the centreline) and heading error (rad, car minus road).

Nothing here imports Gymnasium: the scenario is usable on its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..records import load_records
from ..validation import bounded, check_bounded_fields
from ..vehicle._jit import jit

DS = 0.5  # m, spacing of the centreline table
#: columns of the centreline table, one row every DS of station
ROAD_ROW = load_records(Path(__file__).with_name("rows.toml"))["ROAD"]
ROAD = ROAD_ROW.index
NTR = ROAD_ROW.size
TAIL = 60.0  # m of exit straight tabulated past the exit line (preview needs road ahead)


@dataclass(frozen=True)
class CornerGeometry:
    """One corner, or an S-bend (chicane) of two corners turning opposite ways.

    A second corner (``second_radius`` > 0) follows the first after a straight link of
    ``link_length`` m and turns the other way by ``second_turn_angle``, with the same
    clothoid share; the stations ``s_apex``, ``s2``, ``s3`` and the exit line then belong
    to the second corner (the one whose exit is measured), ``s0`` and ``s1`` to the first.

    Attributes
    ----------
    radius : arc radius R, m.
    turn_angle : total heading change theta, rad (0 < theta <= pi).
    direction : +1 left turn, -1 right turn.
    clothoid_share : share of theta turned in the two clothoids together (0 = pure arc,
        1 = no arc); each clothoid is Lc = clothoid_share R theta long (:meth:`lengths`).
    entry_length : entry straight, m.
    exit_distance : distance from the corner's end to the exit line, m.
    half_width : half the road width, m.
    second_radius : arc radius of the second corner, m (0: a single corner).
    second_turn_angle : heading change of the second corner, rad.
    link_length : straight between the two corners, m.
    """

    radius: float = bounded(0.0, math.inf, "m", "arc radius in m", open_lo=True)
    turn_angle: float = bounded(0.0, math.pi, "rad", "heading change in rad: is it in degrees?",
                                open_lo=True)
    direction: int
    clothoid_share: float = bounded(0.0, 1.0, "", "share of the turn in the clothoids")
    entry_length: float = bounded(0.0, math.inf, "m", "entry straight in m")
    exit_distance: float = bounded(0.0, math.inf, "m", "corner end to exit line in m")
    half_width: float = bounded(0.0, math.inf, "m", "half the road width in m", open_lo=True)
    second_radius: float = bounded(0.0, math.inf, "m", "second arc radius in m (0: none)",
                                   default=0.0)
    second_turn_angle: float = bounded(0.0, math.pi, "rad",
                                       "heading change in rad: is it in degrees?", default=0.0)
    link_length: float = bounded(0.0, math.inf, "m", "straight between the corners in m",
                                 default=0.0)

    def __post_init__(self) -> None:
        """Refuse a geometry outside its documented ranges (it would give stations out of
        order or NaN), naming the field, its value, unit and range."""
        check_bounded_fields(self)
        if self.direction not in (-1, 1):
            raise ValueError(f"CornerGeometry.direction = {self.direction!r} is invalid: "
                             f"expected +1 (left turn) or -1 (right turn)")
        if self.is_chicane and not 0.0 < self.second_turn_angle <= math.pi:
            raise ValueError(f"CornerGeometry.second_turn_angle = {self.second_turn_angle!r} "
                             f"rad is invalid: expected 0 < second_turn_angle <= pi rad for a "
                             f"second corner")

    @property
    def is_chicane(self) -> bool:
        """Whether a second, opposite corner follows the first."""
        return self.second_radius > 0.0

    @property
    def final_direction(self) -> int:
        """Turn direction of the corner whose exit is measured (+1 left, -1 right)."""
        return -self.direction if self.is_chicane else self.direction

    def lengths(self, corner: int = 1) -> tuple[float, float]:
        """Lengths (m) of each clothoid and of the arc of corner 1 or 2 (the second corner's
        are 0 without one): the two clothoids together turn clothoid_share * theta."""
        if corner not in (1, 2):
            raise ValueError(f"corner = {corner!r} is invalid: expected 1 or 2")
        radius, angle = ((self.radius, self.turn_angle) if corner == 1
                         else (self.second_radius, self.second_turn_angle))
        lc = self.clothoid_share * radius * angle
        return lc, radius * angle - lc

    def stations(self) -> dict[str, float]:
        """Stations (m along the centreline) of the corner's landmarks."""
        lc, la = self.lengths(1)
        s0 = self.entry_length
        s1 = s0 + lc
        s2 = s1 + la
        s3 = s2 + lc
        s_second = math.inf
        if self.is_chicane:
            lc2, la2 = self.lengths(2)
            s_second = s3 + self.link_length
            s2 = s_second + lc2 + la2
            s3 = s2 + lc2
            s_apex = s2 - 0.5 * la2
        else:
            s_apex = 0.5 * (s1 + s2)
        s_exit = s3 + self.exit_distance
        return {"s0": s0, "s1": s1, "s_apex": s_apex, "s2": s2, "s3": s3,
                "s_second": s_second, "s_exit": s_exit, "s_end": s_exit + TAIL}

    def n_points(self) -> int:
        """Rows of the centreline table."""
        return int(math.ceil(self.stations()["s_end"] / DS)) + 2


@jit
def _profile(s: float, s0: float, lc: float, la: float, k0: float) -> tuple[float, float]:
    """Heading (rad) and curvature (1/m) at station ``s`` of one corner's piecewise-linear
    curvature profile: from ``s0`` a clothoid of ``lc``, the arc of ``la`` at curvature
    ``k0`` and a clothoid of ``lc`` back to straight."""
    if s <= s0:
        return 0.0, 0.0
    q = s - s0
    if q <= lc:
        return (k0 * q * q / (2.0 * lc) if lc > 0.0 else 0.0), k0 * q / lc
    q -= lc
    if q <= la:
        return k0 * lc / 2.0 + k0 * q, k0
    q -= la
    if q <= lc:
        return k0 * lc / 2.0 + k0 * la + k0 * (q - q * q / (2.0 * lc)), k0 * (1.0 - q / lc)
    return k0 * (lc + la), 0.0


@jit
def _centreline_at(s: float, s0: float, lc: float, la: float, k0: float, s0b: float,
                  lc2: float, la2: float, k0b: float) -> tuple[float, float]:
    """Heading (rad) and curvature (1/m) at station ``s`` of the two corners' profiles
    (:func:`_profile`) added."""
    h1, k1 = _profile(s, s0, lc, la, k0)
    h2, k2 = _profile(s, s0b, lc2, la2, k0b)
    return h1 + h2, k1 + k2


@jit
def build_centreline(table: np.ndarray, n: int, s0: float, lc: float, la: float,
                     k0: float, s0b: float = 1e18, lc2: float = 0.0, la2: float = 0.0,
                     k0b: float = 0.0) -> None:
    """Fill rows 0..n-1 of ``table`` (columns ROAD.x..ROAD.kappa) for the corner.

    ``k0`` = direction / R (1/m).  A second corner starts at ``s0b`` with clothoids
    ``lc2``, arc ``la2`` and arc curvature ``k0b`` (its heading and curvature add to the
    first's; the defaults leave it out).  Heading is exact; positions integrate cos/sin of
    the heading by Simpson's rule over each DS interval (error far below a millimetre).
    """
    x = 0.0
    y = 0.0
    for j in range(n):
        s = j * DS
        heading, kappa = _centreline_at(s, s0, lc, la, k0, s0b, lc2, la2, k0b)
        if j > 0:
            sa = s - DS
            ha = _centreline_at(sa, s0, lc, la, k0, s0b, lc2, la2, k0b)[0]
            hm = _centreline_at(sa + 0.5 * DS, s0, lc, la, k0, s0b, lc2, la2, k0b)[0]
            x += DS * (math.cos(ha) + 4.0 * math.cos(hm) + math.cos(heading)) / 6.0
            y += DS * (math.sin(ha) + 4.0 * math.sin(hm) + math.sin(heading)) / 6.0
        table[j, ROAD.x] = x
        table[j, ROAD.y] = y
        table[j, ROAD.heading] = heading
        table[j, ROAD.kappa] = kappa


@jit
def wrap_angle(a: float) -> float:
    """``a`` wrapped to [-pi, pi)."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@jit
def _dist2(table: np.ndarray, j: int, x: float, y: float) -> float:
    dx = x - table[j, ROAD.x]
    dy = y - table[j, ROAD.y]
    return dx * dx + dy * dy


@jit
def path_frame(table: np.ndarray, n: int, x: float, y: float, psi: float,
               hint: int) -> tuple[int, float, float, float]:
    """Project the pose (x, y, psi) on the centreline.

    A local search from the table row ``hint`` (the previous answer) walks to the nearest
    row, then projects on the chord to its successor.  Returns ``(row, s, e_y, e_psi)``:
    station (m), lateral offset (m, + = left of the centreline) and heading error
    psi - road heading (rad, wrapped).
    """
    j = min(max(hint, 0), n - 2)
    d = _dist2(table, j, x, y)
    while j + 1 < n - 1:
        dn = _dist2(table, j + 1, x, y)
        if dn >= d:
            break
        j += 1
        d = dn
    while j > 0:
        dp = _dist2(table, j - 1, x, y)
        if dp >= d:
            break
        j -= 1
        d = dp
    # chord j -> j+1; step back one chord if the car is behind row j
    h = table[j, ROAD.heading]
    c, sn = math.cos(h), math.sin(h)
    along = (x - table[j, ROAD.x]) * c + (y - table[j, ROAD.y]) * sn
    if along < 0.0 and j > 0:
        j -= 1
    x0, y0 = table[j, ROAD.x], table[j, ROAD.y]
    tx, ty = table[j + 1, ROAD.x] - x0, table[j + 1, ROAD.y] - y0
    norm = math.sqrt(tx * tx + ty * ty)
    tx /= norm
    ty /= norm
    along = (x - x0) * tx + (y - y0) * ty
    e_y = tx * (y - y0) - ty * (x - x0)
    t = min(max(along / DS, 0.0), 1.0)
    hdg = table[j, ROAD.heading] + t * (table[j + 1, ROAD.heading] - table[j, ROAD.heading])
    s = j * DS + along
    return j, s, e_y, wrap_angle(psi - hdg)


@jit
def sample(table: np.ndarray, n: int, s: float, col: int) -> float:
    """Column ``col`` of the centreline table at station ``s`` (m), linearly interpolated
    (held at the ends)."""
    q = s / DS
    if q <= 0.0:
        return table[0, col]
    j = int(q)
    if j >= n - 1:
        return table[n - 1, col]
    t = q - j
    return table[j, col] + t * (table[j + 1, col] - table[j, col])
