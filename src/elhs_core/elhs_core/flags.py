"""Bit flags and tolerant number coercion shared by the core's stream modules.

The ``STATE_*`` bits are those of ``elhs_msgs/CylinderState.flags`` (a test keeps
them in step with the .msg): the sensor side sets the ``*_INVALID`` bits, the valve
side (:mod:`elhs_core.valve_side`) the command bits. The controller's status bits are
in :mod:`elhs_core.controllers.base`.
"""

from __future__ import annotations

import math

__all__ = [
    "FLAG_COMMAND_INVALID",
    "FLAG_COMMAND_REFUSED",
    "FLAG_COMMAND_TIMEOUT",
    "FLAG_END_STOP",
    "FLAG_P1_INVALID",
    "FLAG_P2_INVALID",
    "FLAG_POSITION_INVALID",
    "FLAG_SAFE_COMMAND_ACTIVE",
    "FLAG_SAFE_HOLD",
    "FLAG_SENSOR_FAULT",
    "FLAG_SUPPLY_INVALID",
    "as_float",
    "as_int",
]

FLAG_POSITION_INVALID = 1
"""position_m is not a valid measurement."""
FLAG_P1_INVALID = 2
"""p1_pa is not a valid measurement."""
FLAG_P2_INVALID = 4
"""p2_pa is not a valid measurement."""
FLAG_SUPPLY_INVALID = 8
"""supply_pressure_pa is not a valid measurement (or not measured)."""
FLAG_END_STOP = 16
"""The piston is at (or past) a mechanical end stop."""
FLAG_SENSOR_FAULT = 32
"""A sensor or the acquisition reported a fault."""
FLAG_SAFE_COMMAND_ACTIVE = 64
"""The step that ended at this sample applied the safe command."""
FLAG_COMMAND_INVALID = 128
"""The command held was NaN/Inf or beyond +-rated voltage."""
FLAG_COMMAND_TIMEOUT = 256
"""No valid command within the timeout (or none yet)."""
FLAG_COMMAND_REFUSED = 512
"""Since the last sample a command was refused (future seq, too old, foreign publisher)."""
FLAG_SAFE_HOLD = 1024
"""With FLAG_SAFE_COMMAND_ACTIVE: the safe stop held the rod (category 2: the valve
side's position hold on the trusted position, its voltage in valve_command_v); without
it the safe stop was the valve at null (category 0)."""


def as_int(value: object) -> int | None:
    """An integral sequence number, or None when ``value`` is not one (NaN, 1.5, str)."""
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, int):
        return value
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        return int(value)
    return None


def as_float(value: object) -> float:
    """``value`` as a float, NaN when it cannot be one (huge int, str, None)."""
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        return math.nan
