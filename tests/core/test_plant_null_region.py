"""The valve's null region, the DAC and the I/O latency of the plant (docs/comparison.md)."""

from __future__ import annotations

import dataclasses

import pytest

from elhs_core.model import ModelParams
from elhs_core.params import preset
from elhs_core.plant import Plant, PlantParams

RATED = 10.0
NULL_OFF = {
    "valve_overlap_v": 0.0,
    "valve_threshold_v": 0.0,
    "valve_hysteresis_v": 0.0,
    "valve_null_bias_v": 0.0,
}


def _plant(**kw: object) -> Plant:
    """The eq. 1 plant, no spool dynamics (the spool is the command it receives)."""
    return Plant(ModelParams(), PlantParams(**kw))  # type: ignore[arg-type]


def _spool_v(plant: Plant, u: float) -> float:
    """The command the spool follows after one period with ``u`` sent."""
    plant.step(u)
    return plant.spool * RATED


def _travel(plant: Plant, u: float, steps: int = 50) -> float:
    x0 = plant.x
    for _ in range(steps):
        plant.step(u)
    return plant.x - x0


def test_presets_bench_has_the_null_region_dac_and_latency_and_paper_has_none() -> None:
    bench, paper = preset("bench").plant, preset("paper").plant
    assert bench.valve_null and bench.dac_bits == 16 and bench.io_latency_samples == 1
    assert not paper.valve_null and paper.dac_bits == 0 and paper.io_latency_samples == 0


def test_overlap_meters_no_flow_inside_and_the_excess_beyond_it() -> None:
    overlap = {**NULL_OFF, "valve_null": True, "valve_overlap_v": 0.05}
    assert abs(_travel(_plant(**overlap), 0.045)) < 1e-9  # inside the overlap: no flow
    beyond = _travel(_plant(**overlap), 0.25)
    critical = _travel(_plant(), 0.20)  # a zero-lapped spool opened by the excess
    assert beyond == pytest.approx(critical, rel=1e-9)
    assert _travel(_plant(**overlap), -0.25) == pytest.approx(-beyond, rel=1e-6)


def test_threshold_ignores_small_changes_and_follows_a_large_one() -> None:
    plant = _plant(**{**NULL_OFF, "valve_null": True, "valve_threshold_v": 0.01})
    assert _spool_v(plant, 0.02) == pytest.approx(0.02)
    for u in (0.025, 0.028, 0.021):  # each within 10 mV of the last command it moved for
        assert _spool_v(plant, u) == pytest.approx(0.02)
    assert _spool_v(plant, 0.031) == pytest.approx(0.031)


def test_hysteresis_is_a_play_of_its_width() -> None:
    plant = _plant(**{**NULL_OFF, "valve_null": True, "valve_hysteresis_v": 0.004})
    up = [_spool_v(plant, u) for u in (0.01, 0.02, 0.03)]
    assert up == pytest.approx([0.008, 0.018, 0.028])  # lags the command by half the width
    assert _spool_v(plant, 0.027) == pytest.approx(0.028)  # reversal inside the play: held
    down = [_spool_v(plant, u) for u in (0.02, 0.01)]
    assert down == pytest.approx([0.022, 0.012])  # down sweep 4 mV above the up sweep


def test_null_bias_moves_the_rod_at_zero_command() -> None:
    biased = _travel(_plant(**{**NULL_OFF, "valve_null": True, "valve_null_bias_v": 0.02}), 0.0)
    assert biased == pytest.approx(_travel(_plant(), 0.02), rel=1e-9)
    assert biased > 0.0


def test_dac_quantises_the_command_to_16_bits() -> None:
    lsb = 2 * RATED / 2**16
    plant = _plant(dac_bits=16)
    for u in (0.0001, 0.00016, 1.23456, -3.3):
        plant.step(u)
        assert plant.u_applied == pytest.approx(round(u / lsb) * lsb, abs=1e-15)
        assert abs(plant.u_applied - u) <= 0.5 * lsb + 1e-15


@pytest.mark.parametrize("latency", [1, 3])
def test_io_latency_delays_the_command_by_whole_periods(latency: int) -> None:
    delayed, direct = _plant(io_latency_samples=latency), _plant()
    commands = [0.5, -0.2, 1.0, 0.3, 0.0, 0.7, -0.4]
    for _ in range(latency):
        direct.step(0.0)  # what the delayed valve gets first: the safe command
    xs_delayed = []
    for u in commands:
        delayed.step(u)
        xs_delayed.append(delayed.x)
    xs_direct = []
    for u in commands[: len(commands) - latency]:
        direct.step(u)
        xs_direct.append(direct.x)
    assert xs_delayed[latency:] == pytest.approx(xs_direct, rel=1e-12, abs=1e-15)
    delayed.reset()
    delayed.step(0.9)
    assert delayed.u_applied == 0.0  # the pipe starts at null after a reset


def test_null_region_off_leaves_the_plant_unchanged() -> None:
    base = preset("bench").plant
    off = dataclasses.replace(base, valve_null=False, dac_bits=0, io_latency_samples=0)
    bare = dataclasses.replace(
        off, valve_overlap_v=0.0, valve_threshold_v=0.0, valve_null_bias_v=0.3
    )
    a, b = Plant(ModelParams(), off), Plant(ModelParams(), bare)
    for k in range(200):
        u = 0.3 * ((k % 7) - 3) / 3.0
        a.step(u)
        b.step(u)
    assert (a.x, a.v, a.p1, a.p2) == (b.x, b.v, b.p1, b.p2)
