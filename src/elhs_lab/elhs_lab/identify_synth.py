"""Bags recorded from the offline simulator, for testing and benchmarking the identification
without ROS: the core's closed loop (:func:`elhs_core.runner.run_closed_loop`) written in
the recorder's layout (``state`` and ``command``, the run's parameters in the ``elhs_run``
metadata as the recorder writes them), serialised by rosbags with the workspace's
message definitions.

:data:`CHANGED_PLANT` is the plant of issue 12's figures of merit: the bench preset with
the flow gain x0.8, the bulk modulus x0.7, the valve at 35 Hz and the friction (viscous,
Coulomb, static) x2, none of which the fit is told.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from elhs_core.params import SuiteParams, from_mapping, to_mapping
from elhs_core.runner import run_closed_loop
from elhs_lab.bag import BagWriter, TopicInfo, _store

__all__ = ["CHANGED_PLANT", "EXCITATION", "NOISELESS", "excitation_params", "write_sim_bag"]

CHANGED_PLANT: dict[str, Any] = {
    "plant.valve_gain_scale": 0.8,
    "plant.bulk_modulus_scale": 0.7,
    "plant.spool_natural_frequency_hz": 35.0,
    "model.viscous_damping_n_s_m": 900.0,
    "plant.coulomb_friction_n": 60.0,
    "plant.static_friction_n": 100.0,
}
# the identification run: the low-gain PID on the excitation over 1-19 mm
EXCITATION: dict[str, Any] = {
    "controller.name": "pid",
    "trajectory.name": "excitation",
    "trajectory.amplitude_m": 0.018,
    "trajectory.offset_m": 0.001,
}
NOISELESS: dict[str, Any] = {
    "plant.position_noise_m": 0.0,
    "plant.pressure_noise_pa": 0.0,
    "plant.adc_bits": 0,
}


def excitation_params(
    duration_s: float, plant: Mapping[str, Any] | None = None, noise: bool = True, seed: int = 1
) -> SuiteParams:
    """The bench preset on the excitation, with ``plant`` changes, with or without the
    sensors' noise and ADC."""
    mapping: dict[str, Any] = {"preset": "bench", **EXCITATION, "loop.duration_s": duration_s}
    mapping.update(plant or {})
    mapping["plant.noise_seed"] = seed
    if not noise:
        mapping.update(NOISELESS)
    return from_mapping(mapping)


def write_sim_bag(bag_dir: Path, params: SuiteParams) -> Path:
    """Run ``params`` offline and write the run as a bag at ``bag_dir``."""
    s = run_closed_loop(params).series
    store = _store()
    types = store.types
    header, stamp = types["std_msgs/msg/Header"], types["builtin_interfaces/msg/Time"]
    state_t, command_t = types["elhs_msgs/msg/CylinderState"], types["elhs_msgs/msg/ValveCommand"]
    w = BagWriter(bag_dir)
    tree: dict[str, Any] = {"preset": params.preset}
    tree.update({k: v for k, v in to_mapping(params).items() if k != "preset"})
    w.add_metadata(
        "elhs_run",
        {
            "parameters": yaml.safe_dump({"/**": {"ros__parameters": tree}}, sort_keys=False),
            "git_revision": "offline-simulation",
            "preset": params.preset,
            "controller": params.controller.name,
            "trajectory": params.trajectory.name,
            "mode": "lockstep",
        },
    )
    state = w.add_topic(TopicInfo("/elhs/state", "elhs_msgs/msg/CylinderState"))
    command = w.add_topic(TopicInfo("/elhs/command", "elhs_msgs/msg/ValveCommand"))
    name = params.controller.name
    u_prev = 0.0
    t_s, x, p1, p2, u = (
        s[k].tolist() for k in ("t_s", "position_m", "p1_pa", "p2_pa", "command_v")
    )
    for k in range(len(t_s)):
        ns = round(t_s[k] * 1e9)
        h = header(stamp=stamp(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="")
        log = 1_000_000_000 + ns
        msg = state_t(
            header=h,
            seq=k,
            position_m=x[k],
            p1_pa=p1[k],
            p2_pa=p2[k],
            supply_pressure_pa=float("nan"),
            valve_command_v=u_prev,
            flags=8,
        )
        w.write(state, log, bytes(store.serialize_cdr(msg, state.type)))
        cmd = command_t(header=h, voltage_v=u[k], state_seq=k, controller=name, flags=0)
        w.write(command, log + 1000, bytes(store.serialize_cdr(cmd, command.type)))
        u_prev = u[k]
    w.close()
    return bag_dir
