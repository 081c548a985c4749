"""Brake torque split: the one formula the driver's compiled update and
:meth:`~lsdiff_env.vehicle.params.Brakes.wheel_torques` share."""

from __future__ import annotations

from ._jit import jit


@jit
def wheel_brake_torques(pedal: float, max_torque: float,
                        front_bias: float) -> tuple[float, float]:
    """Brake torque (N m) on each front and each rear wheel at pedal position ``pedal``
    (0..1): ``max_torque`` (all four wheels, N m) split ``front_bias`` to the front axle
    and halved per wheel."""
    front = 0.5 * pedal * max_torque * front_bias
    rear = 0.5 * pedal * max_torque * (1.0 - front_bias)
    return front, rear
