"""ROS parameters of a node, declared from the one schema of the suite (elhs_core.schema).

Each node declares the core sections it uses (``loop``, ``model``, ...) with one ROS
parameter per leaf, named as :func:`elhs_core.params.flatten` names them
(``controller.pid.kp``), plus ``preset`` and its node parameters
(:mod:`elhs_core.node_params`). Each descriptor carries what the declaration says:
the description with its unit, the allowed values (``additional_constraints``), the
range (``FloatingPointRange``/``IntegerRange``), the type (enforced: no dynamic
typing) and ``read_only`` (everything is read-only but what the declaration marks
``runtime`` in a section the node takes changes of). ``ros2 param describe`` on a
running node tells a user everything.

Start-up: the node is created with ``automatically_declare_parameters_from_overrides``
so that the overrides it was given (YAML files, ``-p``) are readable through the public
API. Each override is then checked by the core schema (an unknown name is refused with
the closest valid one, a bad value with what is allowed: one-line
:class:`~elhs_core.errors.ParameterError`; ``main`` prints it and exits 2), undeclared,
and declared again with its typed descriptor and the validated value (an integer
given for a float becomes a float, as in the core). Parameters of sections this node
does not use (``/**`` gives every node every parameter) are checked and dropped.

Runtime changes (set_parameters): rclpy first applies the descriptor (type,
read-only, range; its reason names the parameter, the range and the value), then the
``on_set_parameters`` callback validates the change with the core schema (choices,
relations between fields, the controller's switch rule) and refuses with the core's
one-line message; either way the node keeps running.
"""

from __future__ import annotations

import array
import math
import typing
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from elhs_core import schema
from elhs_core.errors import ParameterError
from elhs_core.node_params import CommonNodeParams, node_defaults, node_section
from elhs_core.params import (
    PRESET_SPEC,
    SuiteParams,
    flatten,
    from_mapping,
    to_mapping,
    unknown_hint,
)

__all__ = ["SuiteParameters", "descriptor", "leaf_specs", "plain_value"]

# Parameters rclpy declares itself on every node.
_RCLPY_OWN = ("use_sim_time", "start_type_description_service")


def plain_value(value: Any) -> Any:
    """A ROS parameter value as the core expects it (arrays as tuples)."""
    if isinstance(value, (array.array, list)):
        return tuple(value)
    if hasattr(value, "tolist"):  # numpy arrays from some rclpy versions
        return tuple(value.tolist())
    return value


def _ros_value(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def leaf_specs(cls: type, prefix: str) -> dict[str, tuple[Any, schema.Spec]]:
    """Full name -> (annotation, spec) of every leaf of a params dataclass tree."""
    return {leaf.name: (leaf.annotation, leaf.spec) for leaf in schema.leaves(cls, prefix)}


def _all_core_specs() -> dict[str, tuple[Any, schema.Spec]]:
    out: dict[str, tuple[Any, schema.Spec]] = {}
    hints = typing.get_type_hints(SuiteParams)
    for section in SuiteParams.SECTIONS:
        out.update(leaf_specs(hints[section], section + "."))
    return out


_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}


def descriptor(name: str, annotation: Any, spec: schema.Spec, read_only: bool) -> Any:
    """The ROS descriptor of one declared parameter."""
    d = ParameterDescriptor()
    d.name = name
    d.description = spec.description + (f" [{spec.unit}]" if spec.unit else "")
    d.additional_constraints = spec.allowed() + (f" ({spec.unit})" if spec.unit else "")
    d.read_only = read_only
    d.dynamic_typing = False
    if typing.get_origin(annotation) is tuple:
        d.type = ParameterType.PARAMETER_DOUBLE_ARRAY
        return d
    d.type = _TYPES[annotation]
    if spec.minimum is None and spec.maximum is None:
        return d
    if annotation is float:
        lo = -math.inf if spec.minimum is None else float(spec.minimum)
        hi = math.inf if spec.maximum is None else float(spec.maximum)
        d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
    elif annotation is int:
        lo_i = -(2**63) if spec.minimum is None else int(spec.minimum)
        hi_i = 2**63 - 1 if spec.maximum is None else int(spec.maximum)
        if spec.zero_or:
            lo_i = 0
        d.integer_range = [IntegerRange(from_value=lo_i, to_value=hi_i, step=1)]
    return d


def _node_specs(classes: Iterable[type]) -> dict[str, tuple[Any, schema.Spec]]:
    out: dict[str, tuple[Any, schema.Spec]] = {}
    for cls in classes:
        prefix = getattr(cls, "SECTION", "")
        out.update(leaf_specs(cls, f"{prefix}." if prefix else ""))
    return out


class SuiteParameters:
    """The declared core sections of one node and its node parameters.

    ``accept`` (optional) is called with the validated :class:`SuiteParams` of a
    runtime change and the changed names; it returns None to accept (and then
    ``commit`` is called after rclpy stored the values) or the reason to refuse.
    """

    def __init__(
        self,
        node: Node,
        sections: Sequence[str],
        tunable: Iterable[str] = (),
        node_classes: Sequence[type] = (),
    ) -> None:
        self.node = node
        self.sections = tuple(sections)
        self.tunable = tuple(tunable)
        self.accept: Callable[[SuiteParams, set[str]], str | None] | None = None
        self.commit: Callable[[SuiteParams], None] | None = None
        self._pending: SuiteParams | None = None
        self.node_classes = (
            CommonNodeParams,
            *[c for c in node_classes if c is not CommonNodeParams],
        )
        overrides = self._take_overrides()
        preset_name = overrides.pop("preset", "bench")
        schema.check_value("preset", str, PRESET_SPEC, preset_name)
        core_specs = _all_core_specs()
        node_names = set(node_defaults())
        known = set(core_specs) | node_names
        for key, value in overrides.items():
            if key not in known:
                raise ParameterError(key, value, unknown_hint(key, sorted(known)))
        # the core: every section is checked (a bad value anywhere is a bad file),
        # this node declares the sections it uses
        self.params = from_mapping(
            {"preset": preset_name, **{k: v for k, v in overrides.items() if k in core_specs}}
        )
        self._core_specs = {
            k: v for k, v in core_specs.items() if k.split(".", 1)[0] in self.sections
        }
        node.declare_parameter(
            "preset",
            preset_name,
            descriptor("preset", str, PRESET_SPEC, True),
            ignore_override=True,
        )
        values = flatten(to_mapping(self.params))
        for name, (annotation, spec) in self._core_specs.items():
            read_only = not (spec.runtime and name.split(".", 1)[0] in self.tunable)
            node.declare_parameter(
                name,
                _ros_value(values[name]),
                descriptor(name, annotation, spec, read_only),
                ignore_override=True,
            )
        # node parameters: all are checked, this node declares its own classes
        node_overrides = {k: v for k, v in overrides.items() if k in node_names}
        self.sections_values: dict[type, Any] = {}
        for cls in (*self.node_classes,):
            self.sections_values[cls] = node_section(cls, node_overrides)
        self._node_specs = _node_specs(self.node_classes)
        self.node_values: dict[str, Any] = {}
        for cls, inst in self.sections_values.items():
            prefix = getattr(cls, "SECTION", "")
            for k, v in flatten(to_mapping(inst)).items():
                self.node_values[f"{prefix}.{k}" if prefix else k] = v
        for name, (annotation, spec) in self._node_specs.items():
            node.declare_parameter(
                name,
                _ros_value(self.node_values[name]),
                descriptor(name, annotation, spec, not spec.runtime),
                ignore_override=True,
            )
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def _take_overrides(self) -> dict[str, Any]:
        """The node's parameter overrides (auto-declared from them), undeclared again."""
        node = self.node
        names = [
            n
            for n in node.list_parameters([], 0).names
            if n not in _RCLPY_OWN and not n.startswith("qos_overrides.")
        ]
        out: dict[str, Any] = {}
        for name in names:
            out[name] = plain_value(node.get_parameter(name).value)
            node.undeclare_parameter(name)
        return out

    # -- values -----------------------------------------------------------------
    def _current(self) -> dict[str, Any]:
        out: dict[str, Any] = {"preset": self.node.get_parameter("preset").value}
        for name in self._core_specs:
            out[name] = plain_value(self.node.get_parameter(name).value)
        return out

    def value(self, name: str) -> Any:
        """A node parameter's value by its full name (``plant_sim.steps``)."""
        return self.node_values[name]

    def section(self, cls: type[Any]) -> Any:
        """The validated node-parameter section of a class (``PlantSimParams``)."""
        return self.sections_values[cls]

    # -- runtime changes --------------------------------------------------------------
    def _on_set(self, changes: list[Parameter]) -> SetParametersResult:
        mapping = self._current()
        changed: set[str] = set()
        node_updates: dict[str, Any] = {}
        for p in changes:
            value = plain_value(p.value)
            if p.name in self._node_specs:
                node_updates[p.name] = value
            elif p.name in mapping:
                mapping[p.name] = value
                changed.add(p.name)
        try:
            params = from_mapping(mapping)
            new_sections: dict[type, Any] = {
                cls: node_section(cls, {**self.node_values, **node_updates})
                for cls in self.node_classes
            }
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if changed and self.accept is not None:
            reason = self.accept(params, changed)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        self._pending = params if changed else None
        self.node_values.update(node_updates)
        self.sections_values.update(new_sections)
        return SetParametersResult(successful=True)

    def _post_set(self, changes: list[Parameter]) -> None:
        if self._pending is not None:
            self.params = self._pending
            self._pending = None
            if self.commit is not None:
                self.commit(self.params)


def overrides_mapping(values: Mapping[str, Any]) -> dict[str, Any]:
    """Tuples as lists, for ``-p`` overrides and YAML."""
    return {k: _ros_value(v) for k, v in values.items()}
