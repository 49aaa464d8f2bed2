"""make tune PARAMS=file: the rig of the file and a margin plant relative to it."""

from __future__ import annotations

from elhs_core.params import from_mapping
from elhs_lab.comparison.tuning import plants, rig_entries


def test_default_plants_are_the_bench_and_its_fixed_margin() -> None:
    nominal, margin = plants()
    assert nominal == {}
    assert margin == {
        "plant.valve_gain_scale": 1.2,
        "plant.mass_scale": 1.5,
        "plant.spool_natural_frequency_hz": 45.0,
    }


def test_a_file_rig_keeps_its_model_and_relative_margins() -> None:
    p = from_mapping({"model.valve_gain_m3_s_v_sqrt_pa": 2.5e-8,
                      "plant.spool_natural_frequency_hz": 36.0,
                      "controller.gismc_ppc.valve_bandwidth_hz": 36.0,
                      "controller.pid.kp": 999.0, "plant.noise_seed": 7})  # fmt: skip
    rig = rig_entries(p)
    assert rig["model.valve_gain_m3_s_v_sqrt_pa"] == 2.5e-8
    assert rig["controller.gismc_ppc.valve_bandwidth_hz"] == 36.0
    assert "controller.pid.kp" not in rig and "plant.noise_seed" not in rig
    assert not any(k.startswith(("trajectory.", "loop.")) for k in rig)
    nominal, margin = plants(rig)
    assert nominal == rig
    assert margin["plant.spool_natural_frequency_hz"] == 27.0
    assert margin["model.valve_gain_m3_s_v_sqrt_pa"] == 2.5e-8
