"""Where the time between a state and its command goes: the nodes' real-time traces.

In real time every node marks when each sample passes a point of the loop (one
monotonic clock on the PC, ``trace`` in its stats file, :meth:`elhs_ros.node.ElhsNode.mark`):
the plant (or bridge) ``state_out`` and ``command_in``, the EDO ``state_in``, the
controller ``state_in``, ``estimate_in`` and ``compute_done``. The path of sample k is
cut into four segments that follow each other in every process layout:

* ``plant_to_edo``: state_out -> EDO state_in (a DDS hop, or a direct call composed);
* ``edo_to_controller``: EDO state_in -> controller estimate_in (the EDO's work, and
  when they run apart its publication and a DDS hop);
* ``controller_law``: the later of the controller's state_in / estimate_in ->
  compute_done;
* ``controller_to_plant``: compute_done -> the plant's command_in (publication and a
  DDS hop, or a direct call composed).

A command is *late* when it reaches the plant after the plant has published the next
sample (its next tick): the step was taken with the previous command (the
fresh-command ratio's complement). For the late commands the breakdown says which
segment was the largest, and how long each was.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from elhs_lab.bags.runstats import PLANT_NODES, node_stats

__all__ = ["SEGMENTS", "trace_breakdown"]

SEGMENTS = ("plant_to_edo", "edo_to_controller", "controller_law", "controller_to_plant")


def _events(stats: Mapping[str, Any]) -> dict[str, dict[int, float]]:
    """``event -> {seq: first time}`` of one node's trace."""
    out: dict[str, dict[int, float]] = {}
    for event, tr in (stats.get("trace") or {}).items():
        times: dict[int, float] = {}
        for seq, t in zip(tr["seq"], tr["t_s"], strict=True):
            times.setdefault(int(seq), float(t))
        out[event] = times
    return out


def _summary_us(values: np.ndarray) -> dict[str, float]:
    if values.size == 0:
        return {}
    p50, p99 = np.percentile(values, [50, 99])
    return {"p50": float(p50), "p99": float(p99), "max": float(values.max())}


def trace_breakdown(stats: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """The segments of every traced sample, and of the late ones (see the module doc)."""
    stats = list(stats)
    plant = _events(node_stats(stats, *PLANT_NODES))
    edo = _events(node_stats(stats, "/edo"))
    ctl = _events(node_stats(stats, "/controller"))
    need = (
        (plant, "state_out"),
        (plant, "command_in"),
        (edo, "state_in"),
        (ctl, "state_in"),
        (ctl, "estimate_in"),
        (ctl, "compute_done"),
    )
    if any(event not in node for node, event in need):
        return {"error": "no complete real-time trace (a lockstep run, or a node missing)"}
    out_t = plant["state_out"]
    seqs = sorted(
        k for k in out_t if k + 1 in out_t and all(k in node[event] for node, event in need)
    )
    if not seqs:
        return {"error": "no sample with every trace point"}

    def col(node: dict[str, dict[int, float]], event: str, shift: int = 0) -> np.ndarray:
        times = node[event]
        return np.array([times[k + shift] for k in seqs])

    t0 = col(plant, "state_out")
    t_edo = col(edo, "state_in")
    t_est = col(ctl, "estimate_in")
    t_law = np.maximum(col(ctl, "state_in"), t_est)
    t_done = col(ctl, "compute_done")
    t_cmd = col(plant, "command_in")
    segments = {
        "plant_to_edo": t_edo - t0,
        "edo_to_controller": t_est - t_edo,
        "controller_law": t_done - t_law,
        "controller_to_plant": t_cmd - t_done,
    }
    latency = t_cmd - t0
    late = t_cmd > col(plant, "state_out", 1)  # after the next tick: not fresh
    stack = np.vstack([segments[name] for name in SEGMENTS])
    largest = np.argmax(stack[:, late], axis=0) if late.any() else np.array([], dtype=int)
    n_late = int(late.sum())
    return {
        "samples": len(seqs),
        "late_commands": n_late,
        "late_ratio": n_late / len(seqs),
        "latency_us": _summary_us(latency * 1e6),
        "segments_us": {name: _summary_us(v * 1e6) for name, v in segments.items()},
        "late_segments_us": {name: _summary_us(v[late] * 1e6) for name, v in segments.items()},
        "largest_segment_of_late": {
            name: (float(np.mean(largest == i)) if n_late else 0.0)
            for i, name in enumerate(SEGMENTS)
        },
    }
