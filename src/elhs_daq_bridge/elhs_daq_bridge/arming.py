"""Why the bridge refused to arm: one reason per pre-arm check, typed.

The ``~/arm`` service (std_srvs/Trigger) answers a refusal with :meth:`Refusal.message`,
``"<reason>: <detail>"``; the orchestrator reads the reason back with
:meth:`Refusal.parse`, never by searching the text.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

__all__ = ["PRE_ARM_PREFIX", "ArmRefusal", "PreArmCheck", "Refusal"]

PRE_ARM_PREFIX = "pre-arm "
"""The bridge's ``/diagnostics`` keys of its pre-arm checks: ``pre-arm <check>``."""


class ArmRefusal(enum.Enum):
    """The pre-arm check that failed."""

    ESTOP = "estop"
    """An emergency stop is latched (publish false on ``estop`` first)."""
    BUS = "bus"
    """The CAN bus is off or the interface is gone."""
    SENSOR_STALE = "sensor_stale"
    """A sensor frame is older than the sensor timeout (or never came)."""
    NO_SAMPLE = "no_sample"
    """No complete sample has come from the DAQ yet."""
    SAMPLE_INVALID = "sample_invalid"
    """The last sample has a channel flagged invalid (voltage window, ADC fault)."""
    PRESSURE = "pressure"
    """A pressure is outside [0, over-pressure trip]."""
    POSITION = "position"
    """The rod is outside the soft stroke: arming there could drive it into an end."""
    VALVE = "valve"
    """The CiA 408 valve refused to enter its active state."""
    NOT_CONFIGURED = "not_configured"
    """The bridge's lifecycle state has no bus open (unconfigured): configure first."""

    @property
    def transient(self) -> bool:
        """A refusal that a bench still starting up gives; worth asking again."""
        return self in (ArmRefusal.SENSOR_STALE, ArmRefusal.NO_SAMPLE)


@dataclass(frozen=True)
class PreArmCheck:
    """One pre-arm check with the value it judged (shown to the operator before arming,
    on ``/diagnostics`` as ``pre-arm <check>``)."""

    check: ArmRefusal
    passed: bool
    value: str

    def line(self) -> str:
        return f"{'ok' if self.passed else 'REFUSED'}: {self.value}"


@dataclass(frozen=True)
class Refusal:
    """A refused arm: the failed check and its values."""

    reason: ArmRefusal
    detail: str

    def message(self) -> str:
        return f"{self.reason.value}: {self.detail}"

    @classmethod
    def parse(cls, message: str) -> Refusal | None:
        """The refusal a ``~/arm`` answer carries (None: not a refusal of the bridge)."""
        code, sep, detail = message.partition(": ")
        if not sep:
            return None
        try:
            return cls(ArmRefusal(code.strip()), detail)
        except ValueError:
            return None
