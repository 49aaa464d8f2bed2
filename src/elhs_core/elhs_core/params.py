"""The one parameter schema of the suite: sections, presets, validation, mappings.

A run is described by :class:`SuiteParams`, a tree of frozen dataclasses, each
validating itself on construction. The offline runner and the ROS nodes both
build it with :func:`from_mapping` (from YAML, CLI ``--set`` or ROS parameters,
flattened as ``section.field`` or ``controller.pid.kp``), so the same value is
refused the same way everywhere, with a one-line :class:`ParameterError`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, TypeVar

from elhs_core import schema
from elhs_core.controllers.asmc import AsmcGains
from elhs_core.controllers.bceso import BcesoGains
from elhs_core.controllers.gismc_ppc import GismcGains
from elhs_core.controllers.gismc_ppc_paper import GismcPaperGains
from elhs_core.controllers.pid import PidffGains, PidGains
from elhs_core.differentiator import LevantParams
from elhs_core.errors import ParameterError
from elhs_core.model import ModelParams
from elhs_core.observer import ObserverParams
from elhs_core.plant import PlantParams
from elhs_core.ppf import PpfParams
from elhs_core.schema import param
from elhs_core.trajectories import TrajectoryParams

__all__ = [
    "CONTROLLER_NAMES",
    "PRESETS",
    "PRESET_SPEC",
    "ControllerParams",
    "LimitsParams",
    "LoopParams",
    "SafeStopParams",
    "SuiteParams",
    "build_section",
    "default_controller",
    "flatten",
    "from_mapping",
    "gains_text",
    "preset",
    "to_mapping",
    "unknown_hint",
]

CONTROLLER_NAMES = ("pid", "pidff", "asmc", "bceso", "gismc_ppc", "gismc_ppc_paper")
PRESETS = ("paper", "bench")


@dataclass(frozen=True)
class LoopParams:
    """Control loop timing: 1 kHz, zero-order hold."""

    SECTION: ClassVar[str] = "loop"

    rate_hz: float = param(1000.0, "control rate (1 / sample period)", "Hz", ge=10.0, le=20000.0)
    duration_s: float = param(10.0, "length of a run", "s", gt=0)

    def __post_init__(self) -> None:
        schema.validate(self)

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class LimitsParams:
    """What a plausible measurement is (docs/safety.md): a sample outside these is
    invalid and gives the safe command at once, as a flagged one does."""

    SECTION: ClassVar[str] = "limits"

    position_min_m: float = param(
        -0.0125, "lowest plausible position: the stroke's lower end with a margin", "m"
    )
    position_max_m: float = param(
        0.0325, "highest plausible position: the stroke's upper end with a margin", "m"
    )
    pressure_max_pa: float = param(
        25.0e6, "highest plausible chamber or supply pressure (lowest: 0)", "Pa", gt=0
    )
    velocity_max_m_s: float = param(
        5.0, "largest physical rod speed: a bigger step in one period is a glitch", "m/s", gt=0
    )
    glitch_tolerance_m: float = param(
        0.5e-3, "position step allowed beyond velocity_max_m_s * period (noise, ADC)", "m", ge=0
    )
    # the bench's P_s * A / m is 1420 m/s^2: no force the cylinder makes does more
    acceleration_max_m_s2: float = param(
        2000.0,
        "largest physical rod acceleration: a position farther from the one the last "
        "speed predicts is a glitch",
        "m/s^2",
        gt=0,
    )
    supply_margin_pa: float = param(
        1.5e6,
        "a chamber or supply pressure above model.supply_pressure_pa plus this is a sensor fault",
        "Pa",
        ge=0,
    )
    # the bench's beta_e / V_c * Q_max is 27 MPa per ms: on its stiff hydraulics only a
    # step beyond the transducer's range is refused; hoses make a rig's bound far lower
    pressure_rate_max_pa_s: float = param(
        3.0e10, "largest physical chamber pressure rate: a bigger step is a glitch", "Pa/s", gt=0
    )

    def __post_init__(self) -> None:
        schema.validate(self)
        if self.position_min_m >= self.position_max_m:
            raise ParameterError(
                "limits.position_min_m",
                self.position_min_m,
                f"must be < limits.position_max_m ({self.position_max_m})",
            )


@dataclass(frozen=True)
class SafeStopParams:
    """What the valve side does when the command cannot be trusted (docs/safety.md,
    IEC 60204-1 stop categories): while the position is trusted, a category 2 stop,
    a proportional position hold where the rod was when the stop began; without a
    trusted position, a category 0 stop, the valve at null
    (:data:`elhs_core.valve_side.SAFE_COMMAND_V`) and the hydraulics off."""

    SECTION: ClassVar[str] = "safe_stop"

    # bench: 400 V/m x 0.226 m/s per V (k_q sqrt(P_s / 2) / A) = a 90 1/s position
    # loop, below the hydraulic resonance (2 zeta w_h ~ 340 1/s at zeta 0.1); its steady
    # offset is the voltage the null bias and the load need over the gain (0.17 mm
    # measured on the bench preset, 0.37 mm at 200 V/m; tests/core/test_safe_stop.py)
    hold_gain_v_m: float = param(
        400.0,
        "gain of the safe stop's position hold (0: no hold, every safe stop puts the valve "
        "at null)",
        "V/m",
        ge=0,
    )
    hold_max_v: float = param(
        2.0, "largest command of the safe stop's position hold", "V", ge=0, le=10.0
    )

    def __post_init__(self) -> None:
        schema.validate(self)


@dataclass(frozen=True)
class ControllerParams:
    """Which law runs (``name``), its output limit, and every law's gains.

    There is no safe-command parameter: the safe command belongs to the valve
    (:data:`elhs_core.valve_side.SAFE_COMMAND_V`, spool at null) and is not tunable.
    """

    SECTION: ClassVar[str] = "controller"

    name: str = param("gismc_ppc", "control law", choices=CONTROLLER_NAMES, runtime=True)
    u_max_v: float = param(10.0, "saturation of the command", "V", gt=0, le=10.0)
    pid: PidGains = field(default_factory=PidGains)
    pidff: PidffGains = field(default_factory=PidffGains)
    asmc: AsmcGains = field(default_factory=AsmcGains)
    bceso: BcesoGains = field(default_factory=BcesoGains)
    gismc_ppc: GismcGains = field(default_factory=GismcGains)
    gismc_ppc_paper: GismcPaperGains = field(default_factory=GismcPaperGains)

    def __post_init__(self) -> None:
        schema.validate(self)


@dataclass(frozen=True)
class SuiteParams:
    """Everything one closed-loop run needs."""

    preset: str = "bench"
    loop: LoopParams = field(default_factory=LoopParams)
    model: ModelParams = field(default_factory=ModelParams)
    plant: PlantParams = field(default_factory=PlantParams)
    differentiator: LevantParams = field(default_factory=LevantParams)
    observer: ObserverParams = field(default_factory=ObserverParams)
    ppf: PpfParams = field(default_factory=PpfParams)
    limits: LimitsParams = field(default_factory=LimitsParams)
    safe_stop: SafeStopParams = field(default_factory=SafeStopParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    trajectory: TrajectoryParams = field(default_factory=lambda: TrajectoryParams(name="sine"))

    SECTIONS: ClassVar[tuple[str, ...]] = (
        "loop",
        "model",
        "plant",
        "differentiator",
        "observer",
        "ppf",
        "limits",
        "safe_stop",
        "controller",
        "trajectory",
    )

    def __post_init__(self) -> None:
        schema.check_value("preset", str, PRESET_SPEC, self.preset)
        if not math.isclose(self.differentiator.dt_s, self.loop.period_s, rel_tol=1e-12):
            raise ParameterError(
                "differentiator.dt_s",
                self.differentiator.dt_s,
                f"must equal the loop period 1 / loop.rate_hz = {self.loop.period_s}",
            )
        if self.trajectory.name == "excitation":
            _check_excitation(self)


def _check_excitation(p: SuiteParams) -> None:
    """The excitation's documented limits: its range [r0, r0 + A] inside the stroke, its
    highest line below a quarter of the control rate."""
    t = p.trajectory
    low, high = sorted((t.offset_m, t.offset_m + t.amplitude_m))
    lo, hi = p.plant.stroke_min_m, p.plant.stroke_max_m
    if low < lo or high > hi:
        raise ParameterError(
            "trajectory.amplitude_m",
            t.amplitude_m,
            f"the excitation spans [{low:g}, {high:g}] m from trajectory.offset_m; it must "
            f"stay within the stroke [{lo:g}, {hi:g}] m (plant.stroke_min_m, stroke_max_m)",
        )
    if t.excitation_f_max_hz > 0.25 * p.loop.rate_hz:
        raise ParameterError(
            "trajectory.excitation_f_max_hz",
            t.excitation_f_max_hz,
            f"must be <= loop.rate_hz / 4 = {0.25 * p.loop.rate_hz:g} Hz",
        )


PRESET_SPEC = schema.Spec("parameter preset: the defaults of every section", choices=PRESETS)

_BENCH_PLANT = PlantParams(
    hydraulic_model="two_chamber",
    spool_dynamics=True,
    valve_null=True,
    dac_bits=16,
    io_latency_samples=1,
    friction=True,
    load=True,
    end_stops=True,
    position_noise_m=1.0e-6,
    pressure_noise_pa=2.0e4,
    adc_bits=16,
)


def gains_text(controller: ControllerParams) -> str:
    """The active law's gains as one line, ``"pidff: kd=1.4e-05, ki=11133.2, ..."``
    (the controller node reports it; the orchestrator compares it with the rig's)."""
    gains = flatten(to_mapping(getattr(controller, controller.name)))
    shown = ", ".join(f"{k}={v:.6g}" for k, v in sorted(gains.items()))
    return f"{controller.name}: {shown}"


def default_controller(trajectory: str) -> str:
    """The law a run gets when none is named: on the identification excitation the
    low-gain ``pid`` (its model-free loop keeps the rod near the reference while the
    plant is not known yet, docs/identification.md), else ``gismc_ppc``."""
    return "pid" if trajectory == "excitation" else "gismc_ppc"


def preset(name: str) -> SuiteParams:
    """The defaults of a preset.

    ``paper``: eq. 1 exactly (load-pressure model, no realism term, no noise).
    ``bench``: two chambers, D633-class spool dynamics and null region (overlap,
    threshold, hysteresis, null bias), a 16-bit DAC and one sample of I/O latency
    on the command, Coulomb/Stribeck friction, an external load, end stops, 1 um
    position and 20 kPa pressure noise, 16-bit ADC quantisation.
    """
    schema.check_value("preset", str, PRESET_SPEC, name)
    if name == "paper":
        return SuiteParams(preset="paper", plant=PlantParams())
    return SuiteParams(preset="bench", plant=_BENCH_PLANT)


def to_mapping(obj: Any) -> dict[str, Any]:
    """A nested plain dict of a params dataclass (tuples as lists), for YAML and JSON."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out[f.name] = to_mapping(value)
        elif isinstance(value, tuple):
            out[f.name] = list(value)
        else:
            out[f.name] = value
    return out


def flatten(mapping: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}`` (the ROS parameter names)."""
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def _unflatten(mapping: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, Mapping):
            value = _unflatten(value)
        parts = key.split(".")
        node = out
        for part in parts[:-1]:
            nxt = node.setdefault(part, {})
            if not isinstance(nxt, dict):
                raise ParameterError(".".join(parts[:-1]), nxt, "is a value, not a section")
            node = nxt
        leaf = parts[-1]
        if isinstance(value, dict) and isinstance(node.get(leaf), dict):
            node[leaf].update(value)
        else:
            node[leaf] = value
    return out


T = TypeVar("T")


def unknown_hint(key: str, names: Sequence[str], prefix: str = "", what: str = "parameter") -> str:
    """``unknown parameter; did you mean plant_sim.command_timeout_s?`` (or the list)."""
    close = difflib.get_close_matches(key, list(names), n=1, cutoff=0.6)
    if close:
        return f"unknown {what}; did you mean {prefix}{close[0]}?"
    return f"unknown {what}; allowed: " + ", ".join(prefix + n for n in names)


def _coerce(name: str, annotation: Any, value: Any) -> Any:
    """Check a leaf's type against the dataclass annotation (int accepted for float)."""
    if annotation is bool:
        if not isinstance(value, bool):
            raise ParameterError(name, value, "must be true or false")
        return value
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(name, value, "must be an integer")
        return value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(name, value, "must be a number")
        return float(value)
    if annotation is str:
        if not isinstance(value, str):
            raise ParameterError(name, value, "must be a string")
        return value
    origin = typing.get_origin(annotation)
    if origin is tuple:
        args = typing.get_args(annotation)
        if not isinstance(value, (list, tuple)) or len(value) != len(args):
            raise ParameterError(name, value, f"must be a list of {len(args)} numbers")
        return tuple(
            _coerce(f"{name}[{i}]", a, v) for i, (a, v) in enumerate(zip(args, value, strict=True))
        )
    return value


def _build(cls: type[T], base: T, mapping: Mapping[str, Any], prefix: str, complete: bool) -> T:
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    for key in mapping:
        if key not in names:
            raise ParameterError(prefix + key, mapping[key], unknown_hint(key, names, prefix))
    changes: dict[str, Any] = {}
    for fname in names:
        full = prefix + fname
        current = getattr(base, fname)
        if fname not in mapping:
            if complete:
                raise ParameterError(full, None, "missing; every parameter must be given")
            continue
        value = mapping[fname]
        if dataclasses.is_dataclass(current):
            if not isinstance(value, Mapping):
                raise ParameterError(full, value, "must be a section (a mapping)")
            changes[fname] = _build(type(current), current, value, full + ".", complete)
        else:
            changes[fname] = _coerce(full, hints[fname], value)
    return dataclasses.replace(base, **changes)  # type: ignore[type-var]


def build_section(cls: type[T], mapping: Mapping[str, Any], prefix: str) -> T:
    """One params dataclass from its defaults and a (nested) mapping, validated."""
    return _build(cls, cls(), _unflatten(mapping), prefix, False)


def from_mapping(mapping: Mapping[str, Any], *, complete: bool = False) -> SuiteParams:
    """Build and validate :class:`SuiteParams` from a (nested or dotted) mapping.

    The ``preset`` key (default ``bench``) gives the defaults that the mapping
    overrides. With ``complete=True`` (a parameter file) every parameter of
    every section must be present. The differentiator's ``dt_s`` follows
    ``loop.rate_hz`` unless given.
    """
    tree = _unflatten(mapping)
    name = tree.pop("preset", "bench")
    base = preset(name)
    for key in tree:
        if key not in SuiteParams.SECTIONS:
            raise ParameterError(
                key, tree[key], unknown_hint(key, ("preset", *SuiteParams.SECTIONS), "", "section")
            )
    loop = _build(LoopParams, base.loop, tree.get("loop", {}), "loop.", complete)
    diff_tree = dict(tree.get("differentiator", {}))
    if "dt_s" not in diff_tree:
        diff_tree["dt_s"] = loop.period_s
    sections: dict[str, Any] = {"loop": loop}
    for section in SuiteParams.SECTIONS[1:]:
        sub = diff_tree if section == "differentiator" else tree.get(section, {})
        if complete and section not in tree:
            raise ParameterError(section, None, "missing section; every section must be given")
        sections[section] = _build(
            type(getattr(base, section)), getattr(base, section), sub, section + ".", complete
        )
    return SuiteParams(preset=name, **sections)
