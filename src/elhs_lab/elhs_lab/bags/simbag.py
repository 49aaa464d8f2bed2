"""A bag in the recorder's layout written without ROS from an offline closed loop.

The core's loop (:func:`elhs_core.runner.run_closed_loop`) as the node suite would
have recorded it in lockstep: ``state`` (with ``valve_command_v``, what the valve
applied over the period that ended at the sample), ``command`` and, if asked,
``status`` and ``estimate``; the run's parameters in the ``elhs_run`` metadata as the
recorder writes them; the messages serialised by rosbags with the workspace's
elhs_msgs definitions, which the bag embeds. For tests and benchmarks that must not
start ROS processes (the identification's, the analysis's in a plain venv).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from elhs_core.params import SuiteParams, to_mapping
from elhs_core.runner import run_closed_loop
from elhs_lab.bags.bag import BagWriter, TopicInfo, type_store

__all__ = ["TOPICS", "write_offline_bag"]

TOPICS = ("state", "command", "status", "estimate")
_TYPES = {
    "state": "CylinderState",
    "command": "ValveCommand",
    "status": "ControllerStatus",
    "estimate": "ObserverEstimate",
}
_FLAG_SUPPLY_INVALID = 8  # a simulated run has no supply pressure sensor


def write_offline_bag(
    bag_dir: Path, params: SuiteParams, topics: Sequence[str] = TOPICS, revision: str = "offline"
) -> Path:
    """Run ``params`` offline and write the run as a bag at ``bag_dir``."""
    unknown = set(topics) - set(TOPICS)
    if unknown:
        raise ValueError(f"topics {sorted(unknown)}: allowed are {', '.join(TOPICS)}")
    s = {k: v.tolist() for k, v in run_closed_loop(params).series.items()}
    store = type_store()
    t = store.types
    header, stamp = t["std_msgs/msg/Header"], t["builtin_interfaces/msg/Time"]
    w = BagWriter(bag_dir)
    tree: dict[str, Any] = {"preset": params.preset}
    tree.update({k: v for k, v in to_mapping(params).items() if k != "preset"})
    w.add_metadata(
        "elhs_run",
        {
            "parameters": yaml.safe_dump({"/**": {"ros__parameters": tree}}, sort_keys=False),
            "git_revision": revision,
            "preset": params.preset,
            "controller": params.controller.name,
            "trajectory": params.trajectory.name,
            "mode": "lockstep",
        },
    )
    out = {n: w.add_topic(TopicInfo(f"/elhs/{n}", f"elhs_msgs/msg/{_TYPES[n]}")) for n in topics}
    name, trajectory = params.controller.name, params.trajectory.name
    nan = float("nan")
    u_prev = 0.0
    for k in range(len(s["t_s"])):
        ns = round(s["t_s"][k] * 1e9)
        h = header(stamp=stamp(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="")
        log = 1_000_000_000 + ns
        msgs: dict[str, Any] = {}
        if "state" in out:
            msgs["state"] = t["elhs_msgs/msg/CylinderState"](
                header=h,
                seq=k,
                position_m=s["position_m"][k],
                p1_pa=s["p1_pa"][k],
                p2_pa=s["p2_pa"][k],
                supply_pressure_pa=nan,
                valve_command_v=u_prev,
                flags=_FLAG_SUPPLY_INVALID,
            )
        if "estimate" in out:
            msgs["estimate"] = t["elhs_msgs/msg/ObserverEstimate"](
                header=h,
                state_seq=k,
                position_m=s["position_m"][k],
                velocity_m_s=s["velocity_est_m_s"][k],
                acceleration_m_s2=s["acceleration_est_m_s2"][k],
                disturbance_m_s3=s["disturbance_est_m_s3"][k],
                adaptive_gain=s["adaptive_gain_m_s4"][k],
                diff_position_m=s["position_m"][k],
                diff_velocity_m_s=s["diff_velocity_m_s"][k],
                diff_acceleration_m_s2=0.0,
                flags=0,
            )
        if "command" in out:
            msgs["command"] = t["elhs_msgs/msg/ValveCommand"](
                header=h, voltage_v=s["command_v"][k], state_seq=k, controller=name, flags=0
            )
        if "status" in out:
            msgs["status"] = t["elhs_msgs/msg/ControllerStatus"](
                header=h,
                state_seq=k,
                controller=name,
                trajectory=trajectory,
                reference_m=s["reference_m"][k],
                reference_velocity_m_s=0.0,
                reference_acceleration_m_s2=0.0,
                reference_jerk_m_s3=0.0,
                error_m=s["error_m"][k],
                ppf_upper_m=s["ppf_upper_m"][k],
                ppf_lower_m=s["ppf_lower_m"][k],
                z1=s["z1"][k],
                sliding_variable=s["sliding_variable"][k],
                command_unsaturated_v=s["command_unsaturated_v"][k],
                command_v=s["command_v"][k],
                compute_time_s=1e-5,
                flags=int(s["flags"][k]),
            )
        for n, msg in msgs.items():  # the state first, what it caused 1 us later
            type_name = out[n].type
            w.write(
                out[n],
                log if n == "state" else log + 1000,
                bytes(store.serialize_cdr(msg, type_name)),
            )
        u_prev = float(s["command_v"][k])
    w.close()
    return bag_dir
