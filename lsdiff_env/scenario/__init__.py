"""The cornering scenario without Gymnasium: corner geometry, path frame, driver model."""

from .driver import PHASES, DriverParams, grip_limit
from .track import CornerGeometry

__all__ = ["PHASES", "CornerGeometry", "DriverParams", "grip_limit"]
