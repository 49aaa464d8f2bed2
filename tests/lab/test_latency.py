"""elhs_lab.analysis.latency: the segments of a state -> command path from the nodes' traces."""

from __future__ import annotations

from typing import Any

import pytest

from elhs_lab.analysis.latency import trace_breakdown

P = 1e-3  # the plant's period


def _stats(delays: list[tuple[float, float, float, float]]) -> list[dict[str, Any]]:
    """Traces of len(delays) samples; sample k's four segments take delays[k] (s)."""
    plant: dict[str, tuple[list[int], list[float]]] = {
        "state_out": ([], []),
        "command_in": ([], []),
    }
    edo: dict[str, tuple[list[int], list[float]]] = {"state_in": ([], [])}
    ctl: dict[str, tuple[list[int], list[float]]] = {
        "state_in": ([], []),
        "estimate_in": ([], []),
        "compute_done": ([], []),
    }

    def put(node: dict[str, tuple[list[int], list[float]]], ev: str, k: int, t: float) -> None:
        node[ev][0].append(k)
        node[ev][1].append(t)

    for k, (a, b, c, d) in enumerate(delays):
        t0 = 10.0 + k * P
        put(plant, "state_out", k, t0)
        put(edo, "state_in", k, t0 + a)
        put(ctl, "state_in", k, t0 + a / 2)  # the state reaches the controller first
        put(ctl, "estimate_in", k, t0 + a + b)
        put(ctl, "compute_done", k, t0 + a + b + c)
        put(plant, "command_in", k, t0 + a + b + c + d)
    put(plant, "state_out", len(delays), 10.0 + len(delays) * P)

    def node(name: str, tr: dict[str, tuple[list[int], list[float]]]) -> dict[str, Any]:
        return {
            "node": f"/elhs/{name}",
            "trace": {e: {"seq": s, "t_s": t} for e, (s, t) in tr.items()},
        }

    return [node("plant_sim", plant), node("edo", edo), node("controller", ctl)]


def test_segments_and_the_late_commands() -> None:
    fast = (100e-6, 50e-6, 20e-6, 100e-6)
    late_hop = (100e-6, 50e-6, 20e-6, 1.5e-3)  # the command hop makes it late
    late_state = (1.2e-3, 50e-6, 20e-6, 100e-6)  # the state hop makes it late
    out = trace_breakdown(_stats([fast] * 96 + [late_hop] * 3 + [late_state]))
    assert out["samples"] == 100
    assert out["late_commands"] == 4 and out["late_ratio"] == pytest.approx(0.04)
    seg = out["segments_us"]
    assert seg["controller_law"]["p50"] == pytest.approx(20.0)
    assert seg["plant_to_edo"]["p50"] == pytest.approx(100.0)
    assert seg["controller_to_plant"]["max"] == pytest.approx(1500.0)
    share = out["largest_segment_of_late"]
    assert share["controller_to_plant"] == pytest.approx(0.75)
    assert share["plant_to_edo"] == pytest.approx(0.25)
    assert out["late_segments_us"]["edo_to_controller"]["p50"] == pytest.approx(50.0)
    assert out["latency_us"]["p50"] == pytest.approx(270.0)


def test_a_run_without_traces_says_so() -> None:
    out = trace_breakdown([{"node": "/elhs/plant_sim", "trace": {}}])
    assert "error" in out
