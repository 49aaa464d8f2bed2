"""``make commission RIG=<file>``: commission a rig in one guided procedure.

    python -m elhs_bringup.commission --rig config/rigs/<rig>.yaml [--out results/commission]
    ros2 run elhs_bringup commission --rig ...

It starts the bridge alone on the rig file's bus (its calibration, trips and watchdogs;
real time; ``command_source: commission``) and, in this process, the node
``/elhs/commission``, which runs the steps of :mod:`elhs_daq_bridge.commissioning` in
order: bus, sensors at rest, the DAQ's output watchdog, estop, polarity and gain (open
loop), then the first closed-loop motion (``elhs_bringup.run --plant rig`` with PID at
conservative gains on a small slow sine, armed with ``--arm yes``: this command is the
operator's confirmation). Each step prints what it measured against its limits; the
first failed step stops the procedure with one line naming the likely cause and what
to check. Everything goes into ``<out>/<rig>/<UTC>/``: ``commission.json``, the HTML
report ``commission.html``, the bridge's log, and the first motion's run folder.

Exit status: 0 every step passed, 1 a step failed, 2 a bad rig file or command line.
The hardware e-stop is never replaced by this: keep a hand on it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from elhs_bringup.recorder import params_yaml
from elhs_bringup.run import (
    DEFAULT_RT_PRIORITY,
    ExitStatus,
    OneLineParser,
    check_rig_bus,
    executable,
    fifo_permitted,
    ros_value,
    workspace_root,
)
from elhs_core.errors import ParameterError
from elhs_core.flags import (
    FLAG_P1_INVALID,
    FLAG_P2_INVALID,
    FLAG_POSITION_INVALID,
    FLAG_SAFE_COMMAND_ACTIVE,
    FLAG_SUPPLY_INVALID,
)
from elhs_core.node_params import BridgeParams, node_section
from elhs_core.params import SuiteParams
from elhs_core.rig import Rig, load_rig, rig_params
from elhs_daq_bridge.arming import Refusal
from elhs_daq_bridge.bridge_core import FAULT
from elhs_daq_bridge.commissioning import (
    Cause,
    Pulse,
    Step,
    StepResult,
    judge_bus,
    judge_estop,
    judge_first_motion,
    judge_polarity,
    judge_rest,
    judge_watchdog,
    two_point_calibration,
)
from elhs_daq_bridge.frames import Codec, bus_load, frame_bits

__all__ = ["FIRST_MOTION", "main", "run"]

NAMESPACE = "/elhs"
NODE = "commission"
FLAG_INVALID = {
    "position_m": FLAG_POSITION_INVALID,
    "p1_pa": FLAG_P1_INVALID,
    "p2_pa": FLAG_P2_INVALID,
    "supply_pa": FLAG_SUPPLY_INVALID,
}
REFUSED = (
    "rejected_unknown_id",
    "rejected_bad_length",
    "rejected_bad_crc",
    "rejected_repeated_counter",
    "rejected_counter_jump",
    "rejected_undecodable",
    "rejected_old_sample",
    "rejected_seq_jump",
)


@dataclasses.dataclass(frozen=True)
class FirstMotion:
    """The first closed-loop motion: PID at conservative gains on a small slow sine."""

    amplitude_m: float = 0.002
    frequency_hz: float = 0.2
    duration_s: float = 10.0
    kp: float = 100.0  # V/m: a tenth of a volt per millimetre
    ki: float = 500.0  # V/(m s)
    kd: float = 0.0
    u_max_v: float = 2.0


FIRST_MOTION = FirstMotion()
PULSE_V, PULSE_S = 0.2, 0.05  # the polarity pulses: +-0.2 V for 50 ms
MIN_MOTION_M, MIN_LOAD_PRESSURE_PA = 0.2e-3, 0.02e6


class StepFailedError(Exception):
    def __init__(self, result: StepResult) -> None:
        super().__init__(result.message)
        self.result = result


class Commissioner:
    """The node ``/elhs/commission`` and the steps it runs against the bridge."""

    def __init__(self, params: SuiteParams, bridge: BridgeParams) -> None:
        import rclpy
        from rclpy.experimental import EventsExecutor
        from std_msgs.msg import Bool
        from std_srvs.srv import Trigger

        from elhs_msgs.msg import BridgeStatus, CylinderState, ValveCommand
        from elhs_ros import topics

        self.params, self.bp = params, bridge
        self.codec = Codec(Path(bridge.dbc_file) if bridge.dbc_file else None)
        self.period_s = params.loop.period_s
        self.node = rclpy.create_node(NODE, namespace=NAMESPACE)
        self.executor = EventsExecutor()
        self.executor.add_node(self.node)
        self._ValveCommand, self._Bool, self._Trigger = ValveCommand, Bool, Trigger
        self.command_pub = self.node.create_publisher(
            ValveCommand, topics.COMMAND, topics.stream_publisher_qos()
        )
        self.estop_pub = self.node.create_publisher(Bool, topics.ESTOP, topics.reliable_qos(10))
        self.node.create_subscription(
            CylinderState, topics.STATE, self._on_state, topics.control_reader_qos()
        )
        self.node.create_subscription(
            BridgeStatus, topics.BRIDGE_STATUS, self._on_status, topics.diagnostics_qos()
        )
        self.status: Any = None
        self.statuses: list[tuple[float, Any]] = []
        self.samples: list[tuple[float, int, float, float, float, float, int]] = []
        self.command: Callable[[float, float], float] | None = None  # (t, x) -> volts
        self._t0 = time.monotonic()
        self._clients: dict[str, Any] = {}

    # -- plumbing -----------------------------------------------------------------------
    def _on_state(self, msg: Any) -> None:
        t = time.monotonic()
        self.samples.append(
            (t, msg.seq, msg.position_m, msg.p1_pa, msg.p2_pa, msg.supply_pressure_pa, msg.flags)
        )
        if self.command is not None:
            v = float(self.command(t, msg.position_m))
            out = self._ValveCommand()
            out.header.stamp = msg.header.stamp
            out.voltage_v = v
            out.state_seq = msg.seq
            out.controller = NODE
            self.command_pub.publish(out)

    def _on_status(self, msg: Any) -> None:
        self.status = msg
        self.statuses.append((time.monotonic(), msg))

    def spin(self, seconds: float, until: Callable[[], bool] | None = None) -> bool:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if until is not None and until():
                return True
            self.executor.spin_once(timeout_sec=min(0.01, max(0.0, end - time.monotonic())))
        return until() if until is not None else True

    def trigger(self, service: str, timeout_s: float = 5.0) -> tuple[bool, str]:
        client = self._clients.get(service)
        if client is None:
            client = self._clients[service] = self.node.create_client(
                self._Trigger, f"{NAMESPACE}/daq_bridge/{service}"
            )
        if not client.wait_for_service(timeout_sec=timeout_s):
            return False, f"no service daq_bridge/{service}"
        future = client.call_async(self._Trigger.Request())
        self.spin(timeout_s, future.done)
        if not future.done():
            return False, f"daq_bridge/{service} did not answer"
        r = future.result()
        return bool(r.success), str(r.message)

    def estop(self, active: bool) -> None:
        msg = self._Bool()
        msg.data = active
        self.estop_pub.publish(msg)

    def arm(self, what: Step) -> None:
        """Arm with 0 V flowing; a refusal fails ``what`` with the bridge's reason."""
        self.command = lambda t, x: 0.0
        ok, message = False, ""
        for _ in range(20):  # a bench just started: its frames not fresh yet
            ok, message = self.trigger("arm")
            refused = Refusal.parse(message)
            if ok or refused is None or not refused.reason.transient:
                break
            self.spin(0.1)
        if not ok:
            raise StepFailedError(
                StepResult(what, (), Cause.BRIDGE_FAULT, f"the bridge refused to arm: {message}")
            )
        self.spin(0.02)

    def disarm(self) -> None:
        self.command = None
        self.trigger("disarm")
        self.spin(0.05)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()

    def _counts(self) -> dict[str, int]:
        s = self.status
        return {
            k: int(getattr(s, k))
            for k in ("samples", "frames_received", "frames_used", "frames_sent", *REFUSED)
        }

    # -- the steps ----------------------------------------------------------------------
    def wait_for_bridge(self, timeout_s: float = 30.0) -> None:
        if not self.spin(timeout_s, lambda: self.status is not None and self.status.samples > 10):
            raise StepFailedError(
                StepResult(Step.BUS, (), Cause.NO_FRAMES, f"no sample in {timeout_s:g} s")
            )

    def step_bus(self, window_s: float = 1.0) -> StepResult:
        self.spin(0.3)
        t0, c0 = self.statuses[-1][0], self._counts()  # as of the last status received
        self.spin(window_s)
        self.spin(1.0, lambda: self.statuses[-1][0] > t0 + window_s)
        t1, c1 = self.statuses[-1][0], self._counts()
        d = {k: c1[k] - c0[k] for k in c0}
        elapsed = t1 - t0
        rate = self.params.loop.rate_hz
        # the DBC's frames at their rates, worst-case stuffing; measured: the frames
        # counted (all 8 bytes), at the same bits per frame
        expected = bus_load(self.codec, self.bp.bitrate, rate)["worst"]
        bits = frame_bits(8)
        measured = (d["frames_received"] + d["frames_sent"]) / elapsed * bits / self.bp.bitrate
        return judge_bus(
            elapsed,
            d["samples"],
            d["frames_received"],
            d["frames_used"],
            {k.removeprefix("rejected_"): d[k] for k in REFUSED},
            rate,
            expected,
            measured,
        )

    def step_sensors(self, window_s: float = 1.0) -> StepResult:
        start = len(self.samples)
        t0 = time.monotonic()
        self.spin(window_s)
        rows = np.array(self.samples[start:], dtype=np.float64).reshape(-1, 7)
        names = ("position_m", "p1_pa", "p2_pa", "supply_pa")
        values = {n: rows[:, 2 + i] for i, n in enumerate(names)}
        flags = rows[:, 6].astype(np.int64)
        invalid = {n: int(np.count_nonzero(flags & FLAG_INVALID[n])) for n in names}
        window = [s for t, s in self.statuses if t >= t0]
        volts = {
            n: float(np.mean([getattr(s, f"{n.split('_')[0]}_v") for s in window]))
            if window
            else math.nan
            for n in names
        }
        soft = (self.bp.soft_stroke_min_m, self.bp.soft_stroke_max_m)
        lim = self.params.limits
        return judge_rest(
            values, volts, invalid, soft, self.params.model.supply_pressure_pa, lim.supply_margin_pa
        )

    def step_watchdog(self) -> StepResult:
        self.arm(Step.DAQ_WATCHDOG)  # armed at 0 V as briefly as can be: the rod drifts
        before = self.status.daq_watchdog_test if self.status is not None else ""
        ok, message = self.trigger("test_daq_watchdog")
        if not ok:
            self.disarm()
            raise StepFailedError(StepResult(Step.DAQ_WATCHDOG, (), Cause.BRIDGE_FAULT, message))
        done = self.spin(3.0, lambda: self.status.daq_watchdog_test not in ("", before))
        ms = float(self.status.daq_watchdog_test_ms) if done else math.nan
        self.disarm()
        return judge_watchdog(
            ms * 1e-3 if math.isfinite(ms) else None,
            self.bp.output_watchdog_ms * 1e-3,
            self.period_s,
        )

    def step_estop(self) -> StepResult:
        self.arm(Step.ESTOP)
        start = len(self.samples)
        t0 = time.monotonic()
        self.estop(True)

        def safe() -> bool:
            return any(s[6] & FLAG_SAFE_COMMAND_ACTIVE and s[0] > t0 for s in self.samples[start:])

        self.spin(0.5, safe)
        first = next((s[0] for s in self.samples[start:] if s[6] & FLAG_SAFE_COMMAND_ACTIVE), None)
        self.spin(0.1)
        armed, refusal = self.trigger("arm")
        if armed:
            self.trigger("disarm")
        self.estop(False)
        self.spin(0.2)
        rearmed, why = self.trigger("arm")
        self.disarm()
        return judge_estop(
            None if first is None else first - t0, armed, refusal, rearmed, self.period_s, why
        )

    def step_polarity(self) -> tuple[StepResult, dict[str, list[float]]]:
        self.arm(Step.POLARITY)
        lo, hi = self.bp.soft_stroke_min_m, self.bp.soft_stroke_max_m
        t0 = time.monotonic()
        gap = 0.1  # at 0 V between pulses: the rod drifts (null bias, load)
        pulses = [
            Pulse(v, 0.1 + i * (PULSE_S + gap), 0.1 + i * (PULSE_S + gap) + PULSE_S, 0.02)
            for i, v in enumerate((PULSE_V, -PULSE_V, -PULSE_V, PULSE_V))
        ]
        aborted = [""]

        def command(t: float, x: float) -> float:
            if not lo <= x <= hi and not aborted[0]:
                aborted[0] = f"the rod reached {x * 1e3:.2f} mm, outside the soft stroke"
            if aborted[0]:
                return 0.0
            rel = t - t0
            return next((p.volts for p in pulses if p.start_s <= rel < p.end_s), 0.0)

        start = len(self.samples)
        self.command = command
        self.spin(pulses[-1].end_s + 0.1)
        faulted = self.status is not None and self.status.state == FAULT
        self.disarm()
        if faulted and not aborted[0]:
            aborted[0] = "the bridge latched a fault: " + "; ".join(self.status.faults)
        rows = np.array(self.samples[start:], dtype=np.float64).reshape(-1, 7)
        t = rows[:, 0] - t0
        trace = {
            "t_s": t.tolist(),
            "position_m": rows[:, 2].tolist(),
            "p1_pa": rows[:, 3].tolist(),
            "p2_pa": rows[:, 4].tolist(),
        }
        result = judge_polarity(
            t,
            rows[:, 2],
            rows[:, 3],
            rows[:, 4],
            pulses,
            MIN_MOTION_M,
            MIN_LOAD_PRESSURE_PA,
            aborted[0],
        )
        return result, trace


# -- the two-point calibration of the position sensor ----------------------------------------
def write_calibration(path: Path, gain_m_v: float, offset_v: float) -> Path:
    """Set ``bridge.position_gain`` and ``bridge.position_offset_v`` in the rig file
    (its comments and layout kept); the previous version is kept beside it, returned.
    A result the rig file's schema refuses restores the previous version and raises."""
    text = path.read_text()
    lines = text.splitlines(keepends=True)
    section = ""
    done = set()
    for i, line in enumerate(lines):
        if line and not line[0].isspace() and line.rstrip().endswith(":"):
            section = line.strip()[:-1]
        key = line.strip().split(":", 1)[0]
        if section == "bridge" and key in ("position_gain", "position_offset_v") and ":" in line:
            indent = line[: len(line) - len(line.lstrip())]
            value = gain_m_v if key == "position_gain" else offset_v
            lines[i] = f"{indent}{key}: {value!r}\n"
            done.add(key)
    if done != {"position_gain", "position_offset_v"}:
        raise ParameterError("--rig", str(path), "has no bridge.position_gain / position_offset_v")
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    backup = path.with_name(f"{path.stem}.{stamp}.bak{path.suffix}")
    backup.write_text(text)
    path.write_text("".join(lines))
    try:
        load_rig(path)
    except ParameterError:
        path.write_text(text)
        raise
    return backup


def calibrate(c: Commissioner, rig: Rig, ends_m: tuple[float, float]) -> int:
    """The operator puts the rod at each end (pump off) and confirms; the position's gain
    and offset from the raw volts there, written to the rig file."""
    volts = []
    for end, x in zip(("retracted", "extended"), ends_m, strict=True):
        try:
            input(
                f"commission: pump off; move the rod by hand to its {end} end "
                f"({x * 1e3:g} mm) and press Enter "
            )
        except EOFError:
            print("commission: calibration needs the operator at this terminal")
            return ExitStatus.FAILED
        t0 = time.monotonic()
        c.spin(0.5)
        read = [float(st.position_v) for t, st in c.statuses if t >= t0]
        volts.append(float(np.mean(read)) if read else math.nan)
        print(f"commission:   {end} end: {volts[-1]:.4f} V ({len(read)} readings)")
    try:
        gain, offset = two_point_calibration(
            volts[0], volts[1], *ends_m, float(rig.bridge["bridge.position_gain"])
        )
    except ValueError as exc:
        print(f"commission: calibration FAILED: {exc}")
        return ExitStatus.FAILED
    backup = write_calibration(rig.path, gain, offset)
    print(
        f"commission: bridge.position_gain = {gain:.6g} m/V, bridge.position_offset_v = "
        f"{offset:.6g} V written to {rig.path} (the previous version: {backup})"
    )
    return ExitStatus.OK


# -- the first closed-loop motion: the real loop, elhs_bringup.run --plant rig ----------------
def first_motion_rig(rig: Rig, fm: FirstMotion, path: Path) -> Path:
    """A copy of the rig file with PID at the conservative gains (nothing else changed)."""
    data = yaml.safe_load(rig.text)
    data["controller"] = {
        "name": "pid",
        "u_max_v": fm.u_max_v,
        "pid": {"kp": fm.kp, "ki": fm.ki, "kd": fm.kd, "kv": 0.0},
    }
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def step_first_motion(
    rig: Rig, out: Path, env: dict[str, str], fm: FirstMotion, offset_m: float
) -> StepResult:
    """The sine from ``offset_m`` (where the rod is, kept inside the soft stroke)."""
    rig_file = first_motion_rig(rig, fm, out / "first_motion_rig.yaml")
    sine = {"offset_m": offset_m, "amplitude_m": fm.amplitude_m, "frequency_hz": fm.frequency_hz}
    cmd = [
        sys.executable,
        "-m",
        "elhs_bringup.run",
        "--plant",
        "rig",
        "--rig",
        str(rig_file),
        "--arm",
        "yes",
        "--controller",
        "pid",
        "--trajectory",
        "sine",
        "--duration",
        f"{fm.duration_s:g}",
        "--out",
        str(out / "first_motion"),
        *[a for k, v in sine.items() for a in ("--set", f"trajectory.{k}={v!r}")],
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=fm.duration_s + 120)
    runs = sorted((out / "first_motion").glob("*/summary.json"))
    if not runs:
        message = (proc.stderr or proc.stdout).strip().splitlines()
        return StepResult(
            Step.FIRST_MOTION,
            (),
            Cause.RUN_FAILED,
            f"the run did not start (exit {proc.returncode}): {message[-1] if message else ''}",
        )
    metrics = json.loads(runs[-1].read_text()).get("metrics") or {}
    # the run's own verdict (exit 4: safety events): its FAILED line names them
    verdict = next(
        (
            ln.split(": ", 1)[-1].strip()
            for ln in proc.stderr.splitlines()
            if ln.startswith("run: FAILED")
        ),
        "",
    )
    return judge_first_motion(
        float(metrics.get("rmse_mm", math.inf)) * 1e-3,
        float(metrics.get("max_abs_error_mm", math.inf)) * 1e-3,
        fm.amplitude_m,
        verdict,
        proc.returncode,
    )


# -- the procedure -------------------------------------------------------------------------------
def _print(result: StepResult) -> None:
    print(f"commission: {result.step.value}: {'passed' if result.passed else 'FAILED'}")
    for c in result.checks:
        print(f"commission:   {c.line()}")
    if not result.passed:
        print(
            f"commission: {result.step.value}: {result.message}: "
            f"{result.cause.value if result.cause else ''}; check: {result.advice}"
        )


def _as_json(result: StepResult) -> dict[str, Any]:
    return {
        "step": result.step.value,
        "passed": result.passed,
        "cause": result.cause.value if result.cause else None,
        "message": result.message,
        "advice": result.advice,
        "checks": [dataclasses.asdict(c) for c in result.checks],
    }


def _bridge_command(rig: Rig, params_file: Path, stats: Path) -> list[str]:
    overrides: dict[str, Any] = {
        **rig.bridge,
        "mode": "realtime",
        "state_source": "daq_bridge",
        "command_source": NODE,
        "stats_file": str(stats),
        "diagnostics_period_s": 0.5,
    }
    args = [
        *executable("elhs_daq_bridge", "daq_bridge", "elhs_daq_bridge.bridge_node"),
        "--ros-args",
        "-r",
        f"__ns:={NAMESPACE}",
        "--params-file",
        str(params_file),
        "--params-file",
        str(workspace_root() / "config" / "nodes.yaml"),
    ]
    for k, v in overrides.items():
        args += ["-p", f"{k}:={ros_value(v)}"]
    return args


def _stop(proc: subprocess.Popen[bytes]) -> None:
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _ends(text: str) -> tuple[float, float]:
    try:
        low, high = (float(v) * 1e-3 for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: the rod's two end positions in mm, LOW,HIGH (e.g. --calibrate=-2.5,22.5)"
        ) from None
    if not low < high:
        raise argparse.ArgumentTypeError(f"{text!r}: LOW must be below HIGH")
    return low, high


def run(args: argparse.Namespace) -> int:
    rig = load_rig(Path(args.rig))
    params = rig_params(rig, {})
    bridge = node_section(BridgeParams, rig.bridge)
    check_rig_bus(rig)
    out = Path(args.out) / rig.name / datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    out.mkdir(parents=True)
    (out / "params.yaml").write_text(params_yaml(params))
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    bridge_env = dict(env)
    if fifo_permitted(DEFAULT_RT_PRIORITY):
        bridge_env["ELHS_RT_PRIORITY"] = str(DEFAULT_RT_PRIORITY)
    print(f"commission: rig {rig.name} ({rig.path}) -> {out}/")
    results: list[StepResult] = []
    traces: dict[str, Any] = {}
    import rclpy

    rclpy.init()
    log = open(out / "daq_bridge.log", "wb")  # noqa: SIM115
    proc = subprocess.Popen(
        _bridge_command(rig, out / "params.yaml", out / "daq_bridge.json"),
        env=bridge_env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    log.close()
    c = Commissioner(params, bridge)
    if args.calibrate is not None:
        try:
            c.wait_for_bridge()
            return calibrate(c, rig, args.calibrate)
        except StepFailedError as exc:
            _print(exc.result)
            return ExitStatus.FAILED
        finally:
            c.close()
            rclpy.try_shutdown()
            _stop(proc)
    try:
        steps: list[Callable[[], StepResult]] = [
            c.step_bus,
            c.step_sensors,
            c.step_watchdog,
            c.step_estop,
        ]
        try:
            c.wait_for_bridge()
            for step in steps:
                results.append(step())
                _print(results[-1])
                if not results[-1].passed:
                    break
            else:
                result, traces["polarity"] = c.step_polarity()
                results.append(result)
                _print(result)
        except StepFailedError as exc:
            results.append(exc.result)
            _print(exc.result)
    finally:
        c.close()
        rclpy.try_shutdown()
        _stop(proc)
    if results and all(r.passed for r in results) and not args.skip_first_motion:
        lo, hi = bridge.soft_stroke_min_m + 1e-3, bridge.soft_stroke_max_m - 1e-3
        at = c.samples[-1][2] if c.samples else lo
        offset = min(max(at, lo), hi - FIRST_MOTION.amplitude_m)
        results.append(step_first_motion(rig, out, env, FIRST_MOTION, offset))
        _print(results[-1])
    passed = bool(results) and all(r.passed for r in results)
    report = {
        "rig": {"name": rig.name, "file": str(rig.path)},
        "utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "passed": passed,
        "steps": [_as_json(r) for r in results],
        "not_run": [s.value for s in Step if s.value not in {r.step.value for r in results}],
        "first_motion": dataclasses.asdict(FIRST_MOTION),
        "traces": traces,
    }
    (out / "commission.json").write_text(json.dumps(report, indent=1) + "\n")
    from elhs_bringup.commission_report import write_report

    write_report(report, out / "commission.html")
    print(f"commission: report {out / 'commission.html'}")
    if passed:
        print(f"commission: rig {rig.name}: every step passed")
        return ExitStatus.OK
    failed = next(r for r in results if not r.passed)
    print(f"commission: FAILED at {failed.step.value}: {failed.message}")
    return ExitStatus.FAILED


def make_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="commission", description=__doc__.splitlines()[0])
    parser.add_argument("--rig", required=True, help="the rig file (config/rigs/<rig>.yaml)")
    parser.add_argument("--out", default="results/commission", help="parent of the report folder")
    parser.add_argument(
        "--calibrate",
        type=_ends,
        metavar="LOW_MM,HIGH_MM",
        help="only the two-point calibration of the position sensor: the rod at each of its "
        "ends (these positions, mm), pump off, the operator confirming each; writes "
        "bridge.position_gain and position_offset_v to the rig file (the old one kept)",
    )
    parser.add_argument(
        "--skip-first-motion",
        action="store_true",
        help="stop after the polarity step (no closed-loop run)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        return run(args)
    except ParameterError as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        return ExitStatus.BAD_PARAMETER


if __name__ == "__main__":
    sys.exit(main())
