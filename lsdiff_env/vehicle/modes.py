"""The differential's states [Fig. 4.8]."""

from enum import IntEnum


class DiffMode(IntEnum):
    """Differential state [Fig. 4.8]: locked, or slipping with one rear wheel faster."""

    LOCKED = 0
    SLIP_21 = 1  # W21 > W22: the clutch torque Tf = +kc p
    SLIP_22 = 2  # W22 > W21: Tf = -kc p
