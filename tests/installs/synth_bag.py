"""A bag in the recorder's layout, written without ROS from an offline closed loop
(elhs_core.runner), for tests that must not start ROS processes. The messages are
serialised by rosbags with the workspace's elhs_msgs definitions, which the bag embeds."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from elhs_core.params import from_mapping, to_mapping
from elhs_core.runner import run_closed_loop
from elhs_lab.bag import BagWriter, TopicInfo, _store


def write_bag(bag_dir: Path, controller: str = "pid", duration_s: float = 0.5) -> Path:
    params = from_mapping({"controller.name": controller, "loop.duration_s": duration_s})
    s = run_closed_loop(params).series
    store = _store()
    t = store.types
    header = t["std_msgs/msg/Header"]
    stamp = t["builtin_interfaces/msg/Time"]
    nan = float("nan")
    w = BagWriter(bag_dir)
    tree: dict[str, Any] = {"preset": params.preset}
    tree.update({k: v for k, v in to_mapping(params).items() if k != "preset"})
    w.add_metadata(
        "elhs_run",
        {
            "parameters": yaml.safe_dump({"/**": {"ros__parameters": tree}}, sort_keys=False),
            "git_revision": "synthetic",
            "preset": params.preset,
            "controller": controller,
            "trajectory": params.trajectory.name,
            "mode": "lockstep",
        },
    )
    topics = {
        name: w.add_topic(TopicInfo(f"/elhs/{name}", f"elhs_msgs/msg/{kind}"))
        for name, kind in (
            ("state", "CylinderState"),
            ("command", "ValveCommand"),
            ("status", "ControllerStatus"),
            ("estimate", "ObserverEstimate"),
        )
    }
    u_prev = 0.0
    for k in range(s["t_s"].size):
        ns = round(s["t_s"][k] * 1e9)
        h = header(stamp=stamp(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="")
        log = 1_000_000_000 + k * 1_000_000
        msgs = {
            "state": t["elhs_msgs/msg/CylinderState"](
                header=h, seq=k, position_m=s["position_m"][k], p1_pa=s["p1_pa"][k],
                p2_pa=s["p2_pa"][k], supply_pressure_pa=nan, valve_command_v=u_prev, flags=8,
            ),
            "estimate": t["elhs_msgs/msg/ObserverEstimate"](
                header=h, state_seq=k, position_m=s["position_m"][k],
                velocity_m_s=s["velocity_est_m_s"][k],
                acceleration_m_s2=s["acceleration_est_m_s2"][k],
                disturbance_m_s3=s["disturbance_est_m_s3"][k],
                adaptive_gain=s["adaptive_gain_m_s4"][k], diff_position_m=s["position_m"][k],
                diff_velocity_m_s=s["diff_velocity_m_s"][k], diff_acceleration_m_s2=0.0, flags=0,
            ),
            "command": t["elhs_msgs/msg/ValveCommand"](
                header=h, voltage_v=s["command_v"][k], state_seq=k, controller=controller, flags=0
            ),
            "status": t["elhs_msgs/msg/ControllerStatus"](
                header=h, state_seq=k, controller=controller, trajectory=params.trajectory.name,
                reference_m=s["reference_m"][k], reference_velocity_m_s=0.0,
                reference_acceleration_m_s2=0.0, reference_jerk_m_s3=0.0,
                error_m=s["error_m"][k], ppf_upper_m=s["ppf_upper_m"][k],
                ppf_lower_m=s["ppf_lower_m"][k], z1=s["z1"][k],
                sliding_variable=s["sliding_variable"][k],
                command_unsaturated_v=s["command_unsaturated_v"][k], command_v=s["command_v"][k],
                compute_time_s=1e-5, flags=int(s["flags"][k]),
            ),
        }  # fmt: skip
        for name, msg in msgs.items():
            type_name = topics[name].type
            w.write(topics[name], log + 1000, bytes(store.serialize_cdr(msg, type_name)))
        u_prev = float(s["command_v"][k])
    w.close()
    return bag_dir
