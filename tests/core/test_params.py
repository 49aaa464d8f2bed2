"""Every bad parameter is refused before anything runs, with a one-line message."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from elhs_core.errors import ParameterError
from elhs_core.paramfile import load_params_file, parse_set
from elhs_core.params import flatten, from_mapping, preset, to_mapping


def refused(mapping: dict[str, object], *, complete: bool = False) -> str:
    with pytest.raises(ParameterError) as info:
        from_mapping(mapping, complete=complete)
    message = str(info.value)
    assert "\n" not in message
    return message


@pytest.mark.parametrize(
    ("mapping", "expected"),
    [
        (
            {"controller.name": "lqr"},
            "controller.name = 'lqr': must be one of pid, pidff, asmc, bceso",
        ),
        (
            {"controller.gismc_ppc_paper.kappa0": -1.0},
            "controller.gismc_ppc_paper.kappa0 = -1.0: must be > 0",
        ),
        ({"controller.pid.kp": 0.0}, "controller.pid.kp = 0.0: must be > 0"),
        ({"controller.asmc.ks": -3.0}, "controller.asmc.ks = -3.0: must be > 0"),
        ({"controller.bceso.k2": 0}, "controller.bceso.k2 = 0.0: must be > 0"),
        ({"observer.l1": 0.0}, "observer.l1 = 0.0: must be > 0"),
        ({"ppf.rho0_m": 0.001}, "ppf.rho0_m = 0.001: must be > ppf.rho_inf_m (0.0015)"),
        ({"plant.stroke_min_m": 0.03}, "plant.stroke_min_m = 0.03: must be < plant.stroke_max_m"),
        ({"plant.hydraulic_model": "x"}, "plant.hydraulic_model = 'x': must be one of"),
        ({"model.mass_kg": float("nan")}, "model.mass_kg = nan: must be a finite number"),
        ({"model.supply_pressure_pa": -1.0}, "model.supply_pressure_pa = -1.0: must be > 0"),
        ({"trajectory.name": "zigzag"}, "trajectory.name = 'zigzag': must be one of"),
        ({"loop.rate_hz": 0.0}, "loop.rate_hz = 0.0: must be in [10, 20000]"),
        ({"plant.friction": "yes"}, "plant.friction = 'yes': must be true or false"),
        ({"plant.substeps": 2.5}, "plant.substeps = 2.5: must be an integer"),
        ({"controller.u_max_v": 24.0}, "controller.u_max_v = 24.0: must be in (0, 10]"),
        # the safe command belongs to the valve (elhs_core.valve_side), not to the tuning
        ({"controller.safe_command_v": 9.0}, "controller.safe_command_v = 9.0: unknown parameter"),
        ({"plant.rated_voltage": 9.0}, "unknown parameter; did you mean plant.rated_voltage_v?"),
        ({"limits.pressure_max_pa": -1.0}, "limits.pressure_max_pa = -1.0: must be > 0"),
        ({"plant.kp": 1.0}, "plant.kp = 1.0: unknown parameter; allowed: "),
        ({"gains.kp": 1.0}, "gains = {'kp': 1.0}: unknown section"),
        ({"preset": "lab"}, "preset = 'lab': must be one of paper, bench"),
        ({"controller.pid": 3}, "controller.pid = 3: must be a section"),
    ],
)
def test_bad_values_are_refused_naming_the_parameter(
    mapping: dict[str, object], expected: str
) -> None:
    assert expected in refused(mapping)


def test_a_parameter_file_missing_a_key_is_refused() -> None:
    full = to_mapping(preset("bench"))
    full["preset"] = "bench"
    from_mapping(full, complete=True)  # the complete set is accepted
    del full["controller"]["asmc"]["lam"]
    assert "controller.asmc.lam = None: missing" in refused(full, complete=True)


def test_round_trip_through_flat_ros_names() -> None:
    p = from_mapping({"preset": "paper", "controller.name": "pid", "controller.pid.kp": 80})
    flat = flatten(to_mapping(p))
    assert flat["controller.pid.kp"] == 80.0
    assert from_mapping({**flat, "preset": "paper"}, complete=True) == p


def test_presets_differ_only_where_documented() -> None:
    paper, bench = preset("paper"), preset("bench")
    assert paper.plant.hydraulic_model == "load_pressure" and not paper.plant.friction
    assert bench.plant.hydraulic_model == "two_chamber"
    assert bench.plant.position_noise_m == 1e-6 and bench.plant.adc_bits == 16
    assert paper.model == bench.model and paper.controller == bench.controller


def test_table_2_gains_are_the_defaults() -> None:
    c = preset("paper").controller
    assert (c.pid.kp, c.pid.ki, c.pid.kd, c.pid.kv) == (50.0, 10.0, 0.1, 0.0)
    assert (c.pidff.kp, c.pidff.ki, c.pidff.kd, c.pidff.kv) == (50.0, 10.0, 0.1, 60.0)
    assert (c.asmc.k1, c.asmc.ks, c.asmc.k3, c.asmc.lam) == (5.0, 45.0, 10.0, 10.0)
    assert (c.bceso.k1, c.bceso.k2, c.bceso.k3) == (25.0, 15.0, 10.0)
    g = c.gismc_ppc_paper
    assert (g.kappa0, g.kappa1, g.kappa2) == (5.0, 35.0, 15.0)
    o = preset("paper").observer
    assert (o.l1, o.alpha1) == (40.0, 0.1)
    ppf = preset("paper").ppf
    assert ppf.rho0_m == pytest.approx((4 * math.pi + 1.5) * 1e-3)
    assert ppf.rho_inf_m == pytest.approx(1.5e-3) and ppf.rate_1_s == 2.0


@pytest.mark.parametrize("name", ["bench", "paper"])
def test_config_files_are_complete_and_in_step_with_the_schema(name: str) -> None:
    from pathlib import Path

    from elhs_core.paramfile import load_params_file, render_config

    path = Path(__file__).resolve().parents[2] / "config" / f"{name}.yaml"
    assert path.read_text() == render_config(name), (
        f"config/{name}.yaml is stale: python -m elhs_lab.cli config --preset {name} "
        f"--out config/{name}.yaml"
    )
    assert from_mapping(load_params_file(path), complete=True) == preset(name)


def test_node_config_and_parameter_reference_are_generated_from_the_declarations() -> None:
    from pathlib import Path

    from elhs_core.paramfile import load_params_file, render_nodes_config, render_reference

    root = Path(__file__).resolve().parents[2]
    nodes = root / "config" / "nodes.yaml"
    assert nodes.read_text() == render_nodes_config(), (
        "config/nodes.yaml is stale: python -m elhs_lab.cli config --nodes > config/nodes.yaml"
    )
    reference = (root / "docs" / "parameters.md").read_text()
    assert reference == render_reference(), (
        "docs/parameters.md is stale: python -m elhs_lab.cli config --reference > "
        "docs/parameters.md"
    )
    from elhs_core.node_params import check_node_overrides, node_defaults

    check_node_overrides(flatten(load_params_file(nodes)))  # the file passes its own schema
    # every declared parameter is in the reference with its unit
    for name in node_defaults():
        assert f"`{name}`" in reference, name
    assert "| `plant.rated_voltage_v` | float | V |" in reference


@pytest.mark.parametrize(
    ("mapping", "expected"),
    [
        (
            {"plant_sim.command_timeout": 0.01},
            "plant_sim.command_timeout = 0.01: unknown parameter; did you mean "
            "plant_sim.command_timeout_s?",
        ),
        ({"plant_sim.command_timeout_s": 0.0}, "plant_sim.command_timeout_s = 0.0: must be in"),
        ({"mode": "fast"}, "mode = 'fast': must be one of lockstep, realtime"),
        ({"seq_window": 0}, "seq_window = 0: must be >= 1"),
        ({"controller_node.max_switch_jump_v": "1"}, "must be a number"),
    ],
)
def test_node_parameters_are_refused_like_the_core_ones(
    mapping: dict[str, object], expected: str
) -> None:
    from elhs_core.node_params import check_node_overrides

    with pytest.raises(ParameterError) as info:
        check_node_overrides(mapping)
    message = str(info.value)
    assert expected in message and "\n" not in message


def test_every_leaf_is_declared_with_a_description() -> None:
    """No parameter without its declaration: the schema is the only source."""
    import dataclasses
    import typing

    from elhs_core.node_params import NODE_SECTIONS
    from elhs_core.params import SuiteParams
    from elhs_core.schema import spec_of

    def leaves(cls: type) -> list[str]:
        out = []
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if dataclasses.is_dataclass(hints[f.name]):
                out += leaves(hints[f.name])
                continue
            spec = spec_of(f)
            assert spec is not None and spec.description, f"{cls.__name__}.{f.name}"
            out.append(f.name)
        return out

    hints = typing.get_type_hints(SuiteParams)
    assert sum(len(leaves(hints[s])) for s in SuiteParams.SECTIONS) > 80
    for cls in NODE_SECTIONS.values():
        assert leaves(cls)


def test_a_mistyped_yaml_file_or_set_value_is_one_line_naming_file_and_line(
    tmp_path: Path,
) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("plant:\n  mass_kg: 4.5\n   substeps: 10\n")
    with pytest.raises(ParameterError) as err:
        load_params_file(path)
    text = str(err.value)
    assert "\n" not in text
    assert text.startswith(f"--params = '{path}': must be valid YAML: line 3, column 12: "), text
    with pytest.raises(ParameterError, match=r"^--params = .*must be a readable file"):
        load_params_file(tmp_path / "missing.yaml")
    with pytest.raises(ParameterError) as err:
        parse_set(["controller.pid.kp=[1, 2"])
    assert "\n" not in str(err.value)
    assert str(err.value).startswith("--set = 'controller.pid.kp=[1, 2': the value must be valid")
