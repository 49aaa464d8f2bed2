"""The rig file: one schema-validated YAML per real bench (``config/rigs/<name>.yaml``).

It holds what differs from rig to rig and must never come from a default:

* ``rig``: its ``name`` (letters, digits, ``-`` and ``_``);
* ``bridge``: the bus (interface, channel, bitrate, DBC file, valve backend), the
  calibration of every channel, the soft stroke limits, the over-pressure trip, the
  command clamp and slew limit, and the watchdog times (the node section of
  :class:`elhs_core.node_params.BridgeParams`; the orchestrator's own fields are not
  allowed);
* ``model``: the plant model of that rig, supply pressure included (identification
  fills it, ``make identify``);
* ``limits``: what a plausible measurement is on that rig (stroke, pressure, speed);
* ``controller``: ``name``, ``u_max_v`` and the gains of that controller for that rig
  (gains of other controllers may follow);
* optionally ``observer``, ``differentiator`` and ``ppf`` (else the bench preset's).

A missing, unknown or out-of-range field is refused with one line naming the field,
its value and what is allowed (:class:`ParameterError`), before anything starts.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from elhs_core import schema
from elhs_core.errors import ParameterError
from elhs_core.model import ModelParams
from elhs_core.node_params import BridgeParams
from elhs_core.params import (
    CONTROLLER_NAMES,
    ControllerParams,
    LimitsParams,
    SafeStopParams,
    SuiteParams,
    build_section,
    flatten,
    from_mapping,
    unknown_hint,
)
from elhs_core.yamlfile import parse_yaml, read_text

__all__ = ["RIG_SECTIONS", "Rig", "load_rig", "rig_params"]

RIG_SECTIONS = (
    "rig",
    "bridge",
    "model",
    "limits",
    "safe_stop",
    "controller",
    "observer",
    "differentiator",
    "ppf",
)
_REQUIRED_SECTIONS = ("rig", "bridge", "model", "limits", "safe_stop", "controller")

# the orchestrator's (one run's length, its start) and lockstep's: never a rig's
_BRIDGE_NOT_IN_RIG = (
    "autostart",
    "configure_at_start",
    "stop_after_samples",
    "lockstep_timeout_s",
)
# software behaviour with safe defaults, given or not
_BRIDGE_OPTIONAL = (
    "fd",
    "data_bitrate",
    "reconnect_period_s",
    "status_rate_hz",
    "sensor_seq_window",
    "sensor_resync_samples",
    "implausible_samples_max",
)
_NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


@dataclass(frozen=True)
class Rig:
    """A validated rig file."""

    name: str
    path: Path
    text: str  # the file as read: recorded in every bag of a run on this rig
    bridge: dict[str, Any]  # ``bridge.<field>``: the bridge node's parameters
    core: dict[str, Any]  # dotted core parameters (``model.mass_kg``, ``controller.name``...)

    @property
    def controller(self) -> str:
        return str(self.core["controller.name"])


def _where(path: Path) -> str:
    return f" (rig file {path})"


def _require(section: str, given: Mapping[str, Any], cls: type, path: Path) -> None:
    """Every leaf of ``cls`` is in ``given`` (dotted names under ``section``)."""
    for leaf in schema.leaves(cls):
        if leaf.name not in given:
            raise ParameterError(
                f"{section}.{leaf.name}", None, f"missing: a rig file gives it{_where(path)}"
            )


def _check(key: str, value: Any, allowed: str, ok: bool, path: Path) -> None:
    if not ok:
        raise ParameterError(key, value, allowed + _where(path))


def load_rig(path: Path) -> Rig:
    """Read and validate a rig file; :class:`ParameterError` names the first bad field."""
    text = read_text(path, "--rig")
    data = parse_yaml(text, path, "--rig")
    if not isinstance(data, dict):
        raise ParameterError("--rig", str(path), "must hold a mapping of sections")
    for key, value in data.items():
        if key not in RIG_SECTIONS:
            raise ParameterError(
                str(key), value, unknown_hint(str(key), RIG_SECTIONS, "", "section") + _where(path)
            )
        if not isinstance(value, dict):
            raise ParameterError(str(key), value, "must be a section (a mapping)" + _where(path))
    for section in _REQUIRED_SECTIONS:
        if section not in data:
            raise ParameterError(section, None, f"missing section{_where(path)}")

    rig = flatten(data["rig"])
    for key in rig:
        _check(f"rig.{key}", rig[key], unknown_hint(key, ("name",), "rig."), key == "name", path)
    name = rig.get("name")
    _check("rig.name", name, "must be given: letters, digits, - and _", bool(name), path)
    _check("rig.name", name, "letters, digits, - and _ only", bool(_NAME.match(str(name))), path)

    bridge = flatten(data["bridge"])
    for key in _BRIDGE_NOT_IN_RIG:
        if key in bridge:
            raise ParameterError(
                f"bridge.{key}", bridge[key], f"set by the run, not by a rig file{_where(path)}"
            )
    _require("bridge", {**bridge, **{k: 0 for k in _BRIDGE_OPTIONAL + _BRIDGE_NOT_IN_RIG}},
             BridgeParams, path)  # fmt: skip
    try:
        bridge_params = build_section(BridgeParams, bridge, "bridge.")
        _require("model", flatten(data["model"]), ModelParams, path)
        _require("limits", flatten(data["limits"]), LimitsParams, path)
        _require("safe_stop", flatten(data["safe_stop"]), SafeStopParams, path)
        core_tree = {s: data[s] for s in RIG_SECTIONS[2:] if s in data}
        ctl = flatten(data["controller"])
        for key in ("name", "u_max_v"):
            if key not in ctl:
                raise ParameterError(
                    f"controller.{key}", None, f"missing: a rig file gives it{_where(path)}"
                )
        controller = str(ctl["name"])
        _check(
            "controller.name",
            controller,
            f"one of {', '.join(CONTROLLER_NAMES)}",
            controller in CONTROLLER_NAMES,
            path,
        )
        gains_cls = type(getattr(ControllerParams(), controller))
        _require(f"controller.{controller}", _sub(ctl, controller), gains_cls, path)
        core = flatten(core_tree)
        params = from_mapping({"preset": "bench", **core})
    except ParameterError as exc:
        if _where(path) in exc.allowed:
            raise
        raise ParameterError(exc.name, exc.value, exc.allowed + _where(path)) from None
    _consistent(params, bridge_params, path)
    return Rig(
        name=str(name),
        path=path,
        text=text,
        bridge={f"bridge.{k}": v for k, v in bridge.items()},
        core=core,
    )


def _sub(flat: Mapping[str, Any], section: str) -> dict[str, Any]:
    head = section + "."
    return {k[len(head) :]: v for k, v in flat.items() if k.startswith(head)}


def _consistent(p: SuiteParams, b: BridgeParams, path: Path) -> None:
    """Values that are each in range but wrong together on one rig."""
    _check(
        "bridge.over_pressure_pa",
        b.over_pressure_pa,
        f"must be above model.supply_pressure_pa ({p.model.supply_pressure_pa:g} Pa): a "
        "chamber reaches supply pressure in normal use",
        b.over_pressure_pa > p.model.supply_pressure_pa,
        path,
    )
    _check(
        "bridge.over_pressure_pa",
        b.over_pressure_pa,
        f"must be at most limits.pressure_max_pa ({p.limits.pressure_max_pa:g} Pa)",
        b.over_pressure_pa <= p.limits.pressure_max_pa,
        path,
    )
    lo, hi = p.limits.position_min_m, p.limits.position_max_m
    _check(
        "bridge.soft_stroke_min_m",
        b.soft_stroke_min_m,
        f"must be inside the plausible stroke [{lo:g}, {hi:g}] m (limits.position_*)",
        lo <= b.soft_stroke_min_m,
        path,
    )
    _check(
        "bridge.soft_stroke_max_m",
        b.soft_stroke_max_m,
        f"must be inside the plausible stroke [{lo:g}, {hi:g}] m (limits.position_*)",
        b.soft_stroke_max_m <= hi,
        path,
    )


def rig_params(rig: Rig, run: Mapping[str, Any]) -> SuiteParams:
    """The run's core parameters on ``rig``: the bench preset, the rig file's sections,
    then the run's own (trajectory, duration; a controller other than the rig's only
    if the rig file holds its gains)."""
    mapping: dict[str, Any] = {"preset": "bench", **rig.core, **run}
    name = str(mapping["controller.name"])
    if name != rig.controller:
        if name not in CONTROLLER_NAMES:
            raise ParameterError("--controller", name, f"one of {', '.join(CONTROLLER_NAMES)}")
        gains_cls = type(getattr(ControllerParams(), name))
        given = _sub(rig.core, f"controller.{name}")
        if any(leaf.name not in given for leaf in schema.leaves(gains_cls)):
            raise ParameterError(
                "--controller",
                name,
                f"the rig file gives every gain of {rig.controller} only, not of {name}"
                + _where(rig.path),
            )
    return from_mapping(mapping)
