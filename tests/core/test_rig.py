"""The rig file (elhs_core.rig): the template loads, and each kind of bad field is
refused with one line naming the field, its value and what is allowed."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from elhs_core.errors import ParameterError
from elhs_core.rig import load_rig, rig_params

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "config" / "rigs" / "example.yaml"


def _write(tmp_path: Path, change: Any) -> Path:
    data = yaml.safe_load(EXAMPLE.read_text())
    change(data)
    path = tmp_path / "rig.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_the_example_is_a_complete_rig() -> None:
    rig = load_rig(EXAMPLE)
    assert rig.name == "example" and rig.controller == "pidff"
    assert rig.bridge["bridge.interface"] == "socketcan" and rig.bridge["bridge.channel"] == "can0"
    assert rig.text == EXAMPLE.read_text()
    params = rig_params(rig, {"trajectory.name": "sine", "loop.duration_s": 2.0})
    assert params.controller.name == "pidff"
    assert params.controller.pidff.kp == rig.core["controller.pidff.kp"]
    assert params.model.supply_pressure_pa == rig.core["model.supply_pressure_pa"]


def _del(section: str, key: str) -> Any:
    return lambda d: d[section].pop(key)


def _set(section: str, key: str, value: Any) -> Any:
    return lambda d: d[section].__setitem__(key, value)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (_del("bridge", "p1_gain"), r"^bridge\.p1_gain = None: missing: a rig file gives it"),
        (_del("model", "area_m2"), r"^model\.area_m2 = None: missing"),
        (_del("limits", "pressure_max_pa"), r"^limits\.pressure_max_pa = None: missing"),
        (lambda d: d["controller"]["pidff"].pop("kv"), r"^controller\.pidff\.kv = None: missing"),
        (lambda d: d.pop("model"), r"^model = None: missing section"),
        (_set("bridge", "p1_gian", 1.0), r"^bridge\.p1_gian = 1\.0: unknown.*p1_gain"),
        (lambda d: d.__setitem__("plant", {}), r"^plant = \{\}: unknown section"),
        (_set("bridge", "autostart", True), r"^bridge\.autostart = True: set by the run"),
        (_set("bridge", "p1_gain", -3.0), r"^bridge\.p1_gain = -3\.0: must be > 0"),
        (_set("bridge", "interface", "serial9"), r"^bridge\.interface = 'serial9': must be one of"),
        (_set("model", "mass_kg", 0.0), r"^model\.mass_kg = 0\.0: "),
        (_set("rig", "name", "my rig!"), r"^rig\.name = 'my rig!': letters, digits"),
        (_set("controller", "name", "lqr"), r"^controller\.name = 'lqr': one of"),
        (
            _set("bridge", "over_pressure_pa", 15.0e6),
            r"^bridge\.over_pressure_pa = 15000000\.0: must be above model\.supply_pressure_pa",
        ),
        (
            _set("bridge", "soft_stroke_max_m", 0.05),
            r"^bridge\.soft_stroke_max_m = 0\.05: must be inside the plausible stroke",
        ),
    ],
)
def test_a_bad_rig_file_is_refused_naming_the_field(
    tmp_path: Path, change: Any, message: str
) -> None:
    path = _write(tmp_path, change)
    with pytest.raises(ParameterError, match=message) as info:
        load_rig(path)
    text = str(info.value)
    assert "\n" not in text and f"(rig file {path})" in text


def test_another_controller_needs_its_gains_in_the_rig_file(tmp_path: Path) -> None:
    rig = load_rig(EXAMPLE)
    with pytest.raises(ParameterError, match=r"^--controller = 'pid': the rig file gives"):
        rig_params(rig, {"controller.name": "pid"})
    path = _write(
        tmp_path,
        lambda d: d["controller"].__setitem__(
            "pid", {"kp": 100.0, "ki": 10.0, "kd": 0.0, "kv": 0.0}
        ),
    )
    assert rig_params(load_rig(path), {"controller.name": "pid"}).controller.pid.kp == 100.0


def test_not_a_mapping_and_unreadable(tmp_path: Path) -> None:
    bad = tmp_path / "list.yaml"
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(ParameterError, match=r"^--rig = .*must hold a mapping"):
        load_rig(bad)
    with pytest.raises(ParameterError, match=r"^--rig = .*must be a readable file"):
        load_rig(tmp_path / "missing.yaml")
