"""Child process of the safety and parameter tests: a fake peer of one node.

    python fake_peer.py SCENARIO

``stale_state``: plays the plant for the EDO and controller (real-time mode): 351
valid states at 1 kHz, then silence. Reports the answers and the delay and content of
the first stale-state safe command after the silence.

``plant_commands``: plays the controller for a lockstep plant: answers each state
with 1 V, but NaN for state 3, +Inf for state 5 and 50 V for state 7. Reports the
flags of every state and the voltage the valve applied (truth).

``plant_timeout``: answers a real-time plant for 50 states, then stops. Reports the
flags of the states that follow.

``set_params``: drives the controller node's parameter service and feeds it states
and estimates, then asks for runtime changes. Reports each result.

Prints one line ``RESULT <json>``.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from elhs_core.realtime import realtime_priority
from elhs_lab.analysis.stalls import read_steal_s
from elhs_msgs.msg import (
    ControllerStatus,
    CylinderState,
    ObserverEstimate,
    PlantGroundTruth,
    ValveCommand,
)

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
P_MID = 8.05e6


NAMESPACE = "/elhs"
_EXECUTOR: SingleThreadedExecutor | None = None


def spin_once(timeout_s: float) -> None:
    """One wake-up of every node of this process."""
    assert _EXECUTOR is not None
    _EXECUTOR.spin_once(timeout_sec=max(0.0, timeout_s))


def spin_for(node: Node, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        spin_once(min(0.01, end - time.monotonic()))


def spin_until(predicate: Any, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        spin_once(min(0.01, end - time.monotonic()))
    return bool(predicate())


def extra_node(name: str) -> Node:
    """Another node of this process, in the suite's namespace (another source's name)."""
    assert _EXECUTOR is not None
    node = rclpy.create_node(name, namespace=NAMESPACE)
    _EXECUTOR.add_node(node)
    return node


def wait_matched(node: Node, endpoints: list[Any], timeout_s: float = 30.0) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        ok = all(
            (
                e.get_subscription_count()
                if hasattr(e, "get_subscription_count")
                else e.get_publisher_count()
            )
            > 0
            for e in endpoints
        )
        if ok:
            spin_for(node, 0.5)
            return
        spin_for(node, 0.05)
    raise SystemExit("peers not matched")


def wait_diagnostic(
    node: Node,
    targets: list[str],
    key: str,
    timeout_s: float = 30.0,
    want: Callable[[str], bool] = lambda value: value == "true",
) -> None:
    """Waits until each node of ``targets`` (FQN) reports ``key`` true (or a value that
    ``want`` takes) on /diagnostics: ``ready`` (as the orchestrator waits: inputs
    matched and sources named), ``sources known`` (every source it trusts named in its
    graph; before that it answers this peer's data with the safe command, as an unnamed
    publisher's), or ``subscribers <topic>`` (its writer has matched that many readers:
    only then does a reader get its samples, whatever the reader's side says)."""
    seen: dict[str, str] = {}

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            for kv in st.values:
                if kv.key == key:
                    seen[st.name] = kv.value

    sub = node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, QOS)
    try:
        if not spin_until(lambda: all(want(seen.get(t, "")) for t in targets), timeout_s):
            raise SystemExit(f"{targets}: not {key} ({seen})")
    finally:
        node.destroy_subscription(sub)


CONTROL_NODES = [f"{NAMESPACE}/edo", f"{NAMESPACE}/controller"]


def state(seq: int, x: float = 0.0) -> CylinderState:
    msg = CylinderState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(seq * 1_000_000, 1_000_000_000)
    msg.seq = seq
    msg.position_m = x
    msg.p1_pa = P_MID
    msg.p2_pa = P_MID
    msg.supply_pressure_pa = math.nan
    msg.flags = CylinderState.FLAG_SUPPLY_INVALID
    return msg


def publish_sample(spub: Any, epub: Any, seq: int, x: float) -> None:
    """State ``seq`` at ``x`` and the estimate that goes with it (as the EDO would send)."""
    s = state(seq, x)
    e = ObserverEstimate()
    e.header = s.header
    e.state_seq = seq
    e.position_m = x
    spub.publish(s)
    epub.publish(e)


def stale_state(node: Node) -> dict[str, Any]:
    """351 states at 1 kHz, then none: the controller's answers, and its stale safe
    command after the last state."""
    pub = node.create_publisher(CylinderState, "/elhs/state", QOS)
    got: list[tuple[float, ValveCommand]] = []
    status: list[tuple[float, ControllerStatus]] = []
    node.create_subscription(
        ValveCommand, "/elhs/command", lambda m: got.append((time.monotonic(), m)), QOS
    )
    node.create_subscription(
        ControllerStatus, "/elhs/status", lambda m: status.append((time.monotonic(), m)), QOS
    )
    est_sub = node.create_subscription(ObserverEstimate, "/elhs/estimate", lambda m: None, QOS)
    wait_matched(node, [pub, est_sub, *node.subscriptions])
    wait_diagnostic(node, [f"{NAMESPACE}/controller"], "sources known")
    # the controller's writers have matched this peer's readers (under load that came
    # more than the test's 0.35 s after this side's match: the status was never sent)
    for topic in ("command", "status"):
        wait_diagnostic(
            node,
            [f"{NAMESPACE}/controller"],
            f"subscribers {NAMESPACE}/{topic}",
            want=lambda value: value.isdigit() and int(value) >= 1,
        )
    t_next = time.monotonic()
    sent_at: dict[int, float] = {}
    steal0 = read_steal_s()
    for seq in range(351):
        while time.monotonic() < t_next:
            spin_once(t_next - time.monotonic())
        pub.publish(state(seq))
        sent_at[seq] = time.monotonic()
        t_next += 0.001
    last = sent_at[350]
    spin_for(node, 0.2)
    stolen = max(b - a for a, b in zip(steal0, read_steal_s(), strict=True))
    stale = [(t, m) for t, m in got if t > last and m.state_seq == 350 and m.flags & 4]
    stale_status = [
        m for t, m in status if t > last and m.flags & ControllerStatus.FLAG_STALE_STATE
    ]
    return {
        "stale_delay_s": stale[0][0] - last if stale else None,
        "stale_voltage": stale[0][1].voltage_v if stale else None,
        "stale_status_flags": stale_status[0].flags if stale_status else None,
        "commands": len(got),
        "good_answers": sum(1 for _, m in got if not m.flags & 4),
        "answer_delay_p99_s": _p99(_first_answers(got, sent_at, 351)),
        "steal_s": stolen,
    }


def _first_answers(
    got: list[tuple[float, ValveCommand]], sent_at: dict[int, float], below: int
) -> list[float]:
    """State sent -> first command for it received, s, for the states below ``below``."""
    first: dict[int, float] = {}
    for t, m in got:
        if m.state_seq < below and m.state_seq in sent_at:
            first.setdefault(m.state_seq, t - sent_at[m.state_seq])
    return list(first.values())


def _p99(values: list[float]) -> float | None:
    return sorted(values)[int(0.99 * (len(values) - 1))] if values else None


def plant_commands(node: Node) -> dict[str, Any]:
    pub = node.create_publisher(ValveCommand, "/elhs/command", QOS)
    states: dict[int, int] = {}
    valve: dict[int, float] = {}
    applied: dict[int, float] = {}

    def on_state(m: CylinderState) -> None:
        states[m.seq] = m.flags
        valve[m.seq] = m.valve_command_v
        u = {3: math.nan, 5: math.inf, 7: 50.0}.get(m.seq, 1.0)
        cmd = ValveCommand()
        cmd.voltage_v = u
        cmd.state_seq = m.seq
        pub.publish(cmd)

    node.create_subscription(CylinderState, "/elhs/state", on_state, QOS)
    node.create_subscription(
        PlantGroundTruth,
        "/elhs/truth",
        lambda m: applied.__setitem__(m.seq, m.valve_command_applied_v),
        QOS,
    )
    end = time.monotonic() + 30.0
    while len(states) < 20 and time.monotonic() < end:
        spin_once(0.05)
    spin_for(node, 0.2)
    return {"flags": states, "valve": valve, "applied": applied}


def plant_timeout(node: Node) -> dict[str, Any]:
    pub = node.create_publisher(ValveCommand, "/elhs/command", QOS)
    states: list[tuple[int, int]] = []

    def on_state(m: CylinderState) -> None:
        states.append((m.seq, m.flags))
        if m.seq < 50:
            cmd = ValveCommand()
            cmd.voltage_v = 0.5
            cmd.state_seq = m.seq
            pub.publish(cmd)

    node.create_subscription(CylinderState, "/elhs/state", on_state, QOS)
    end = time.monotonic() + 30.0
    while (not states or states[-1][0] < 400) and time.monotonic() < end:
        spin_once(0.05)
    return {"states": states}


def _param(name: str, value: Any) -> Parameter:
    v = ParameterValue()
    if isinstance(value, bool):
        v.type, v.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, float):
        v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, int):
        v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, value
    else:
        v.type, v.string_value = ParameterType.PARAMETER_STRING, value
    return Parameter(name=name, value=v)


def _call(node: Node, client: Any, request: Any) -> Any:
    future = client.call_async(request)
    end = time.monotonic() + 10.0
    while not future.done() and time.monotonic() < end:
        spin_once(0.05)
    return future.result()


def set_params(node: Node) -> dict[str, Any]:
    setc = node.create_client(SetParameters, "/elhs/controller/set_parameters")
    getc = node.create_client(GetParameters, "/elhs/controller/get_parameters")
    if not setc.wait_for_service(timeout_sec=30.0) or not getc.wait_for_service(timeout_sec=30.0):
        raise SystemExit("no parameter service")

    def set_one(name: str, value: Any) -> dict[str, Any]:
        res = _call(node, setc, SetParameters.Request(parameters=[_param(name, value)]))
        r = res.results[0]
        return {"successful": r.successful, "reason": r.reason}

    def get(name: str) -> Any:
        res = _call(node, getc, GetParameters.Request(names=[name]))
        v = res.values[0]
        return {1: v.bool_value, 2: v.integer_value, 3: v.double_value, 4: v.string_value}.get(
            v.type
        )

    out: dict[str, Any] = {}
    out["bad_gain"] = set_one("controller.pid.kp", -1.0)
    out["bad_name"] = set_one("controller.name", "nope")
    out["read_only"] = set_one("loop.rate_hz", 500.0)
    out["good_gain"] = set_one("controller.pid.kp", 60.0)
    out["kp_after"] = get("controller.pid.kp")
    out["name_after_bad"] = get("controller.name")
    # feed samples with an error of 2 mm so the laws' commands differ
    # the peer plays the plant (this node, `plant_sim`) and the EDO (a node `edo`):
    # the sources the controller trusts
    spub = node.create_publisher(CylinderState, "/elhs/state", QOS)
    epub = extra_node("edo").create_publisher(ObserverEstimate, "/elhs/estimate", QOS)
    cmds: list[ValveCommand] = []
    csub = node.create_subscription(ValveCommand, "/elhs/command", cmds.append, QOS)
    wait_matched(node, [spub, epub, csub])
    wait_diagnostic(node, [f"{NAMESPACE}/controller"], "sources known")
    for seq in range(20):
        publish_sample(spub, epub, seq, 0.002)
        spin_for(node, 0.002)
    spin_for(node, 0.3)
    out["commands_before_switch"] = len(cmds)
    out["strict_limit"] = set_one("controller_node.max_switch_jump_v", 0.0)
    out["switch_refused"] = set_one("controller.name", "pid")
    out["name_after_refused"] = get("controller.name")
    out["loose_limit"] = set_one("controller_node.max_switch_jump_v", 20.0)
    out["switch_accepted"] = set_one("controller.name", "pid")
    out["name_after_switch"] = get("controller.name")
    return out


# -- the topic attacks of docs/safety.md (test_attacks.py) ------------------------------------


def _diag_values(store: dict[str, Any]) -> Any:
    """A /diagnostics callback keeping, per node, its last level, message and values and
    the highest level it ever reported."""

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            prev = store.get(st.name, {})
            store[st.name] = {
                "level": int.from_bytes(st.level, "little")
                if isinstance(st.level, bytes)
                else int(st.level),
                "message": st.message,
                "values": {kv.key: kv.value for kv in st.values},
                "max_level": prev.get("max_level", 0),
                "messages": prev.get("messages", []),
            }
            cur = store[st.name]
            cur["max_level"] = max(cur["max_level"], cur["level"])
            if cur["level"] >= 2 and len(cur["messages"]) < 5:
                cur["messages"].append(st.message)

    return on_diag


def _command(seq: int, voltage_v: float) -> ValveCommand:
    cmd = ValveCommand()
    cmd.voltage_v = voltage_v
    cmd.state_seq = seq
    cmd.controller = "fake_peer"
    return cmd


def impostor(node: Node, first: int = 300, count: int = 4000) -> dict[str, Any]:
    """A second process publishing 5 V on `command` with matching seqs, for ``count``
    states from state ``first`` (or 100 states after the first it sees, if it joins the
    run later: on a loaded machine it may), against a real-time suite; then it leaves."""
    diags: dict[str, Any] = {}
    node.create_subscription(DiagnosticArray, "/diagnostics", _diag_values(diags), QOS)
    truth: dict[int, float] = {}
    node.create_subscription(
        PlantGroundTruth,
        "/elhs/truth",
        lambda m: truth.__setitem__(m.seq, m.valve_command_applied_v),
        QOS,
    )
    pub: list[Any] = [None]
    sent: list[int] = []
    states: list[tuple[int, int, float]] = []
    left = [False]
    window: list[int] = []  # [start, stop)

    def on_state(m: CylinderState) -> None:
        states.append((m.seq, m.flags, m.valve_command_v))
        if not window:
            start = max(first, m.seq + 100)
            window[:] = [start, start + count]
        start, stop = window
        if pub[0] is None and not left[0] and m.seq >= start - 100:
            pub[0] = node.create_publisher(ValveCommand, "/elhs/command", QOS)
        if pub[0] is not None and start <= m.seq < stop:
            pub[0].publish(_command(m.seq, 5.0))
            sent.append(m.seq)
        elif pub[0] is not None and m.seq >= stop:
            node.destroy_publisher(pub[0])
            pub[0] = None
            left[0] = True

    node.create_subscription(CylinderState, "/elhs/state", on_state, QOS)
    if not spin_until(lambda: bool(states), 90.0):
        raise SystemExit("no state from the suite")
    last = [time.monotonic(), len(states)]

    def quiet() -> bool:  # the plant has stopped publishing for 1 s
        if len(states) != last[1]:
            last[:] = [time.monotonic(), len(states)]
        return time.monotonic() - last[0] > 1.0

    spin_until(quiet, 60.0)
    plant = diags.get(f"{NAMESPACE}/plant_sim", {})
    return {
        "sent": sent,
        "states": states,
        "truth": truth,
        "plant_max_level": plant.get("max_level"),
        "plant_error_messages": plant.get("messages", []),
        "plant_values": plant.get("values", {}),
    }


def future_command(node: Node) -> dict[str, Any]:
    """Plays the named controller (this node is `/elhs/controller`) for a lockstep plant:
    answers state k with 0.01 * k V, and before the answer to state 5 sends one command
    for state_seq 5 + 1e6 (9 V)."""
    pub = node.create_publisher(ValveCommand, "/elhs/command", QOS)
    states: dict[int, tuple[int, float]] = {}
    applied: dict[int, float] = {}
    sent: dict[int, float] = {}

    def on_state(m: CylinderState) -> None:
        states[m.seq] = (m.flags, m.valve_command_v)
        if m.seq == 5:
            pub.publish(_command(m.seq + 1_000_000, 9.0))
        sent[m.seq] = 0.01 * m.seq
        pub.publish(_command(m.seq, sent[m.seq]))

    node.create_subscription(CylinderState, "/elhs/state", on_state, QOS)
    node.create_subscription(
        PlantGroundTruth,
        "/elhs/truth",
        lambda m: applied.__setitem__(m.seq, m.valve_command_applied_v),
        QOS,
    )
    spin_until(lambda: len(states) >= 30 and len(applied) >= 30, 60.0)
    spin_for(node, 0.2)
    return {"states": states, "applied": applied, "sent": sent}


def _lockstep_plant(
    node: Node, positions: dict[int, float], extra: dict[int, tuple[int, float]]
) -> dict[str, Any]:
    """Plays the named plant (this node is `/elhs/plant_sim`) for the real EDO and
    controller in lockstep: sends state k (position ``positions[k]``) and waits for its
    command and estimate before the next one. ``extra[k] = (seq, x)``: one more state
    sent just before state k."""
    pub = node.create_publisher(CylinderState, "/elhs/state", QOS)
    cmds: dict[int, list[tuple[float, int]]] = {}
    status: dict[int, int] = {}
    ests: dict[int, tuple[int, float]] = {}
    diags: dict[str, Any] = {}
    node.create_subscription(
        ValveCommand,
        "/elhs/command",
        lambda m: cmds.setdefault(m.state_seq, []).append((m.voltage_v, m.flags)),
        QOS,
    )
    node.create_subscription(
        ControllerStatus, "/elhs/status", lambda m: status.__setitem__(m.state_seq, m.flags), QOS
    )
    node.create_subscription(
        ObserverEstimate,
        "/elhs/estimate",
        lambda m: ests.__setitem__(m.state_seq, (m.flags, m.diff_velocity_m_s)),
        QOS,
    )
    node.create_subscription(DiagnosticArray, "/diagnostics", _diag_values(diags), QOS)
    wait_matched(node, [pub, *list(node.subscriptions)[:3]])
    wait_diagnostic(node, CONTROL_NODES, "ready")
    for k in sorted(positions):
        if k in extra:
            seq, x = extra[k]
            pub.publish(state(seq, x))
        pub.publish(state(k, positions[k]))
        if not spin_until(lambda k=k: k in cmds and k in ests, 10.0):
            break
    spin_for(node, 1.0)  # the diagnostics after the last sample (period 0.2 s)
    return {
        "commands": cmds,
        "status": status,
        "estimates": ests,
        "edo": diags.get(f"{NAMESPACE}/edo", {}).get("values", {}),
        "controller": diags.get(f"{NAMESPACE}/controller", {}).get("values", {}),
    }


def _sine(k: int) -> float:
    return 0.01 * math.sin(2 * math.pi * 0.5 * k * 0.001)


def future_state(node: Node) -> dict[str, Any]:
    """One state with seq 30 + 1e6 among good ones (sent just before state 30)."""
    return _lockstep_plant(node, {k: _sine(k) for k in range(80)}, {30: (1_000_030, _sine(30))})


def implausible_state(node: Node) -> dict[str, Any]:
    """A finite, unflagged position of 1e6 m at sample 40, a NaN at sample 55 and a step
    glitch inside the range (0.03 m) at sample 70."""
    positions = {k: _sine(k) for k in range(100)}
    positions[40] = 1e6
    positions[55] = math.nan
    positions[70] = 0.03
    return _lockstep_plant(node, positions, {})


GARBAGE = [
    b"garbage",
    b"\x00\x01\x00\x00\xff",
    # a CDR header, a stamp, then a frame_id string length of 4 GB
    b"\x00\x01\x00\x00" + b"\x01\x00\x00\x00" * 2 + b"\xf0\xff\xff\xff" + b"x" * 16,
]


def garbage_state(node: Node) -> dict[str, Any]:
    """Raw undecodable bytes on `state` between good states, from the named plant."""
    pub = node.create_publisher(CylinderState, "/elhs/state", QOS)
    cmds: dict[int, tuple[float, int]] = {}
    diags: dict[str, Any] = {}
    node.create_subscription(
        ValveCommand,
        "/elhs/command",
        lambda m: cmds.__setitem__(m.state_seq, (m.voltage_v, m.flags)),
        QOS,
    )
    node.create_subscription(ObserverEstimate, "/elhs/estimate", lambda m: None, QOS)
    node.create_subscription(DiagnosticArray, "/diagnostics", _diag_values(diags), QOS)
    wait_matched(node, [pub, *list(node.subscriptions)[:2]])
    wait_diagnostic(node, CONTROL_NODES, "ready")
    for k in range(20):
        if k == 10:
            for data in GARBAGE:
                pub.publish(data)
        pub.publish(state(k, _sine(k)))
        if not spin_until(lambda k=k: k in cmds, 10.0):
            break
    spin_for(node, 1.0)
    return {
        "garbage_sent": len(GARBAGE),
        "commands": cmds,
        "edo": diags.get(f"{NAMESPACE}/edo", {}).get("values", {}),
        "controller": diags.get(f"{NAMESPACE}/controller", {}).get("values", {}),
    }


def describe(node: Node) -> dict[str, Any]:
    """describe_parameters of the running plant and controller."""
    wanted = {
        "plant_sim": ["plant_sim.command_timeout_s", "model.mass_kg"],
        "controller": ["controller.pid.kp", "model.mass_kg", "controller_node.max_switch_jump_v"],
    }
    out: dict[str, Any] = {}
    for target, names in wanted.items():
        client = node.create_client(DescribeParameters, f"{NAMESPACE}/{target}/describe_parameters")
        if not client.wait_for_service(timeout_sec=30.0):
            raise SystemExit(f"no describe_parameters on {target}")
        res = _call(node, client, DescribeParameters.Request(names=names))
        out[target] = {
            d.name: {
                "type": d.type,
                "description": d.description,
                "additional_constraints": d.additional_constraints,
                "read_only": d.read_only,
                "dynamic_typing": d.dynamic_typing,
                "floating_point_range": [
                    [r.from_value, r.to_value, r.step] for r in d.floating_point_range
                ],
                "integer_range": [[r.from_value, r.to_value] for r in d.integer_range],
            }
            for d in res.descriptors
        }
    return out


def safe_command(node: Node) -> dict[str, Any]:
    """The safe command is no parameter at runtime, and a gain change toward it is taken
    beyond max_switch_jump_v: plays plant (this node) and EDO for the controller."""
    setc = node.create_client(SetParameters, "/elhs/controller/set_parameters")
    if not setc.wait_for_service(timeout_sec=30.0):
        raise SystemExit("no parameter service")

    def set_one(name: str, value: Any) -> dict[str, Any]:
        res = _call(node, setc, SetParameters.Request(parameters=[_param(name, value)]))
        r = res.results[0]
        return {"successful": r.successful, "reason": r.reason}

    out: dict[str, Any] = {"runtime_safe_command": set_one("controller.safe_command_v", 9.0)}
    spub = node.create_publisher(CylinderState, "/elhs/state", QOS)
    epub = extra_node("edo").create_publisher(ObserverEstimate, "/elhs/estimate", QOS)
    cmds: dict[int, tuple[float, int]] = {}
    node.create_subscription(
        ValveCommand,
        "/elhs/command",
        lambda m: cmds.__setitem__(m.state_seq, (m.voltage_v, m.flags)),
        QOS,
    )
    wait_matched(node, [spub, epub, *node.subscriptions])
    wait_diagnostic(node, [f"{NAMESPACE}/controller"], "sources known")

    def sample(seq: int) -> None:
        publish_sample(spub, epub, seq, 0.002)
        spin_until(lambda: seq in cmds, 10.0)

    for seq in range(10):
        sample(seq)
    out["strict_limit"] = set_one("controller_node.max_switch_jump_v", 0.0)
    out["away_from_safe"] = set_one("controller.pid.kp", 2000.0)
    out["toward_safe"] = set_one("controller.pid.kp", 5.0)
    for seq in range(10, 12):
        sample(seq)
    out["commands"] = cmds
    return out


SCENARIOS: dict[str, tuple[Any, str, str]] = {
    # scenario: (function, node name, namespace): the peer takes the name of the source
    # it plays, so that the nodes trust it (docs/safety.md: only the named source is used)
    "stale_state": (stale_state, "plant_sim", NAMESPACE),
    "plant_commands": (plant_commands, "controller", NAMESPACE),
    "plant_timeout": (plant_timeout, "controller", NAMESPACE),
    "set_params": (set_params, "plant_sim", NAMESPACE),
    "impostor": (impostor, "impostor", "/"),
    "future_command": (future_command, "controller", NAMESPACE),
    "future_state": (future_state, "plant_sim", NAMESPACE),
    "implausible_state": (implausible_state, "plant_sim", NAMESPACE),
    "garbage_state": (garbage_state, "plant_sim", NAMESPACE),
    "describe": (describe, "fake_peer", "/"),
    "safe_command": (safe_command, "plant_sim", NAMESPACE),
}


def main(scenario: str) -> int:
    global _EXECUTOR
    realtime_priority()  # as the nodes: before rclpy.init, so DDS threads inherit it
    func, name, namespace = SCENARIOS[scenario]
    rclpy.init()
    _EXECUTOR = SingleThreadedExecutor()
    node = rclpy.create_node(name, namespace=namespace)
    _EXECUTOR.add_node(node)
    try:
        result = func(node)
        print("RESULT " + json.dumps(result), flush=True)
        return 0
    finally:
        _EXECUTOR.shutdown()
        for n in _EXECUTOR.get_nodes():
            n.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
