"""One run of the node suite: ``python -m elhs_bringup.run`` (what ``make run`` calls).

Starts the recorder, the EDO, the controller and the plant simulator as separate
processes (ros2launch is not installable here; ``launch/suite.launch.py`` does the
same on a bench PC), waits until every node reports on /diagnostics that its
endpoints are matched, starts the plant (``~/start``), waits until the plant has run
its samples, stops the plant, EDO and controller with SIGINT, lets the recorder
drain and stops it, then computes the summary from the bag and prints it.

Run folder ``<out>/<UTC time>_<controller>_<trajectory>/``: the bag
(``metadata.yaml``, ``<folder>_0.mcap``), ``summary.json``, ``params.yaml`` (the full
parameter set the nodes got), ``stats/<node>.json`` (messages each node sent) and
``logs/<node>.log``.

Options: ``--controller --trajectory --duration --mode lockstep|realtime --preset``,
``--params FILE`` (instead of ``config/<preset>.yaml``), ``--set key=value``
(core parameter, repeatable), ``--node-set key=value`` (node parameter such as
``plant_sim.command_timeout_s``), ``--compose none|control|all`` (how the nodes share
processes, below), ``--out``.

Processes (``--compose``): ``none``, every node its own process; ``control``, the EDO
and the controller in one (``edo_controller``); ``all``, the critical path (plant or
bridge, EDO, controller) in one process with direct hand-over
(:mod:`elhs_bringup.critical_path`), the recorder apart. Default: ``all`` in real time
(the best loop a user can get here, see docs/node-suite.md), ``none`` in lockstep
(``all`` is refused there: nothing would pace the loop for the recorder).

Exit status (the reason is printed in one line, ``run: FAILED (<status>): ...``):

* 0: every process exited cleanly, the valve never needed its safe command, nothing
  is missing from the bag (lockstep);
* 1: a process failed, died or was killed (named with its signal), or messages are
  missing;
* 2: a bad parameter or option (one line naming it; nothing started, no run folder);
* 3: the run diverged (error beyond the divergence limit or an end stop);
* 4: safety events: the valve applied the safe command (invalid, refused or timed-out
  commands), or the controller answered invalid or stale states with it;
* 5: a foreign publisher was on ``command`` or ``state`` (an intruder).

When several hold, the highest number wins; all reasons are printed. A stall of the
real-time loop longer than the command timeout is status 4 when the suite caused it
(its loop thread ran, slept or waited for the CPU: :mod:`elhs_lab.analysis.stalls`), and a note,
not a failure, when the host did (steal time: the hypervisor did not run the PC); the
simulated cylinder pauses over either.
"""

from __future__ import annotations

import argparse
import enum
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

from elhs_bringup.layout import (
    COMPOSE,
    EMULATOR,
    PLANT_NAMES,
    PROGRAMS,
    PlantKind,
    layout_for,
)
from elhs_bringup.recorder import params_yaml, run_folder_name
from elhs_core.errors import ParameterError
from elhs_core.metrics import percentile
from elhs_core.node_params import MODES, check_node_overrides
from elhs_core.paramfile import load_params_file, parse_set
from elhs_core.params import (
    CONTROLLER_NAMES,
    PRESETS,
    SuiteParams,
    default_controller,
    from_mapping,
    gains_text,
)
from elhs_core.rig import Rig, load_rig, rig_params
from elhs_core.trajectories import TRAJECTORY_NAMES
from elhs_daq_bridge.arming import PRE_ARM_PREFIX, Refusal
from elhs_lab.analysis.stalls import HostSampler, StallCause, host_report, stalls_of
from elhs_lab.comparison.experiments import (
    TUNED_GAINS_FILE,
    GainSet,
    choose_gain_set,
    gain_values,
)
from elhs_lab.revision import git_revision

__all__ = [
    "DEFAULT_RT_PRIORITY",
    "START_TIMEOUT_S",
    "ExitStatus",
    "OneLineParser",
    "Suite",
    "check_rig_bus",
    "emulator_argv",
    "executable",
    "fifo_permitted",
    "free_port",
    "main",
    "make_parser",
    "process_priority",
    "ros_value",
    "run",
    "workspace_root",
]

NAMESPACE = "/elhs"


def workspace_root() -> Path:
    env = os.environ.get("ELHS_ROOT")
    if env and (Path(env) / "config").is_dir():
        return Path(env)
    for base in (Path.cwd(), *Path(__file__).resolve().parents):
        if (base / "config" / "nodes.yaml").is_file():
            return base
    return Path.cwd()


def executable(package: str, name: str, module: str) -> list[str]:
    """``lib/<package>/<name>`` as ``ros2 run`` finds it; else ``python -m module``
    (``module``: the module's name, then any arguments of its own)."""
    try:
        from ament_index_python.packages import get_package_prefix

        path = Path(get_package_prefix(package)) / "lib" / package / name
        if path.is_file() and os.access(path, os.X_OK):
            return [str(path)]
    except Exception:
        pass
    return [sys.executable, "-m", *module.split()]


DEFAULT_RT_PRIORITY = 20
"""SCHED_FIFO priority of the critical-path process of a real-time run in the layout
``all`` unless ``--rt-priority`` says otherwise (the recorder runs just below it, see
:func:`recorder_priority`). Not the default of the layouts with a process per node:
there the plant, EDO and controller at FIFO took most of two cores and left the
recorder, at normal priority, too little time: the likely cause of a test run with an
extra process that recorded 3156 of 5000 truth messages."""

RECORDER_PRIORITY_BELOW = 10
"""How far below the critical path the recorder's SCHED_FIFO priority is."""


def recorder_priority(rt_priority: int) -> int:
    """The recorder's SCHED_FIFO priority in a run whose critical path has
    ``rt_priority`` (0: both at normal priority). Below the critical path, which always
    preempts it, and above every process at normal priority: at normal priority, a busy
    neighbour (an impostor peer in a test, a CI job) took its time and it lost 12316 of
    30000 messages of a 6 s run (the publishers keep 5000 each: 5 s of backlog)."""
    if rt_priority <= 0:
        return 0
    return max(1, rt_priority - RECORDER_PRIORITY_BELOW)


def process_priority(program: str, rt_priority: int) -> int:
    """The SCHED_FIFO priority of a run's ``program`` (0: normal priority): the recorder
    below the critical path; the critical path and the emulator (the DAQ's stand-in) at
    ``rt_priority``. (The emulator one above it was tried: over CAN on this 2-core VM,
    with the host stealing 20-43 % of the CPU meanwhile, the critical path then went
    87-184 ms without handling a frame while arming, 5 of 5 runs; at the same priority
    each run armed and latched the 5 ms sensor watchdog within seconds, 4 of 4, with
    0.2-15 % steal: inconclusive, so the priorities stay as they were.)"""
    if rt_priority <= 0:
        return 0
    if program == "recorder":
        return recorder_priority(rt_priority)
    return rt_priority


def fifo_permitted(priority: int) -> bool:
    """Whether this user may run a process at SCHED_FIFO ``priority`` (root, CAP_SYS_NICE
    or an rtprio limit; a container may refuse even root): tried in a short child."""
    probe = f"import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param({priority}))"
    try:
        done = subprocess.run(
            [sys.executable, "-S", "-c", probe], capture_output=True, timeout=10, check=False
        )
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0


def resolve_rt_priority(requested: int | None, mode: str, compose: str = "all") -> tuple[int, str]:
    """The priority a run uses, and a note for the operator when the default could not
    be had: ``requested`` None is the default (real time in the layout ``all``:
    DEFAULT_RT_PRIORITY if permitted, else normal priority; lockstep or another
    layout: normal)."""
    if requested is not None:
        if not 0 <= requested <= 99:
            raise ParameterError("--rt-priority", requested, "0 (normal priority) to 99")
        return requested, ""
    if mode != "realtime" or compose != "all":
        return 0, ""
    if fifo_permitted(DEFAULT_RT_PRIORITY):
        return DEFAULT_RT_PRIORITY, ""
    return 0, (
        f"SCHED_FIFO {DEFAULT_RT_PRIORITY} is not permitted for this user: normal priority "
        "(the loop meets its deadlines less often; docs/node-suite.md, real-time priority)"
    )


def free_port() -> int:
    """A free UDP port on 127.0.0.1 (the loopback CAN link of ``--plant emulator``)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


START_TIMEOUT_S = 60.0
"""How long a program may take to open its bag or bus: a loaded 2-core machine took more
than 15 s for the emulator's start (imports and the plant kernel's first load)."""


class ArmPolicy(enum.Enum):
    """Who arms the bridge: the run (``auto``: the emulator, a simulated bench), the
    operator's confirmation (``ask``) or the operator's ``--arm yes``. A rig never
    arms ``auto``."""

    AUTO = "auto"
    ASK = "ask"
    YES = "yes"


@dataclass
class NodeHealth:
    level: int = 0
    message: str = ""
    values: dict[str, str] = field(default_factory=dict)
    stamp: float = 0.0


class TriggerRefusedError(RuntimeError):
    """A std_srvs/Trigger service answered success = false; ``answer`` is its message."""

    def __init__(self, service: str, answer: str) -> None:
        super().__init__(f"{service} refused: {answer}")
        self.service = service
        self.answer = answer


class Monitor:
    """The orchestrator's own rclpy node: /diagnostics in, the plant's ~/start out."""

    def __init__(self) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from std_srvs.srv import Trigger

        from elhs_ros import topics

        self._rclpy = rclpy
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("run_orchestrator", namespace=NAMESPACE)
        self.health: dict[str, NodeHealth] = {}
        self.node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, topics.diagnostics_qos()
        )
        self._trigger = Trigger
        self._clients: dict[str, Any] = {}
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def _on_diag(self, msg: Any) -> None:
        for st in msg.status:
            self.health[st.name] = NodeHealth(
                st.level, st.message, {kv.key: kv.value for kv in st.values}, time.monotonic()
            )

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return
            self.executor.spin_once(timeout_sec=min(left, 0.05))

    def value(self, node: str, key: str) -> str | None:
        h = self.health.get(f"{NAMESPACE}/{node}")
        return None if h is None else h.values.get(key)

    def trigger(self, service: str, timeout_s: float = 10.0) -> str:
        """Call a std_srvs/Trigger service (``plant_sim/start``, ``daq_bridge/arm``)."""
        client = self._clients.get(service)
        if client is None:
            client = self._clients[service] = self.node.create_client(
                self._trigger, f"{NAMESPACE}/{service}"
            )
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise RuntimeError(f"{service} service not available")
        future = client.call_async(self._trigger.Request())
        end = time.monotonic() + timeout_s
        while not future.done() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)
        if not future.done():
            raise RuntimeError(f"{service} did not answer")
        result = future.result()
        if not result.success:
            raise TriggerRefusedError(service, str(result.message))
        return str(result.message)

    def close(self) -> None:
        self.node.destroy_node()
        self._rclpy.try_shutdown()


def emulator_argv(
    channel: str,
    mode: str,
    params: Path,
    ready_file: Path | None = None,
    extra: Sequence[str] = (),
) -> list[str]:
    """The bench emulator's command line on the loopback UDP bus (``channel``
    ``LOCAL>PEER``), as a run, the launch file and a test (a rig's DAQ) start it."""
    return [
        sys.executable,
        "-m",
        "elhs_daq_bridge.emulator",
        "--interface",
        "udp",
        "--channel",
        channel,
        "--mode",
        mode,
        "--params",
        str(params),
        *(["--ready-file", str(ready_file)] if ready_file is not None else []),
        *extra,
    ]


class Suite:
    """The processes of one run, for the CLI and the tests."""

    def __init__(
        self,
        params: SuiteParams,
        run_dir: Path,
        mode: str = "lockstep",
        compose: str | None = None,
        node_params: dict[str, Any] | None = None,
        env: dict[str, str] | None = None,
        rt_priority: int = 0,
        plant: str = "sim",
        rig: Rig | None = None,
        arm: ArmPolicy = ArmPolicy.AUTO,
    ) -> None:
        self.params = params
        self.plant = plant
        self.layout = layout_for(plant, compose, mode)
        if (self.layout.plant is PlantKind.RIG) != (rig is not None):
            raise ParameterError("--rig", rig and str(rig.path), "given with --plant rig only")
        self.rig = rig
        self.arm_policy = arm
        self.plant_node = self.layout.plant_node
        self.over_can = self.layout.over_can
        # the bridge's and the emulator's UDP ports on 127.0.0.1 (elhs_daq_bridge.udp_bus)
        emulated = self.layout.plant is PlantKind.EMULATOR
        self.can_ports = (free_port(), free_port()) if emulated else (0, 0)
        self.run_dir = run_dir
        self.mode = mode
        self.compose = self.layout.compose
        self.node_params = dict(node_params or {})
        self.env = dict(os.environ if env is None else env)
        self.env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self.env["PYTHONUNBUFFERED"] = "1"
        self.rt_priority = rt_priority
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.exit_codes: dict[str, int | None] = {}
        self.monitor: Monitor | None = None
        self.root = workspace_root()
        self.t_started = 0.0
        self.t_done = 0.0
        self._cpu0: dict[str, float] = {}
        self._cpu1: dict[str, float] = {}
        # real time: the host's steal and the loop thread's scheduling, sampled apart
        # from the loop (elhs_lab.analysis.stalls names each stall's cause from them)
        self.host = HostSampler() if mode == "realtime" else None

    # -- processes ----------------------------------------------------------------------
    def programs(self) -> list[str]:
        return self.layout.programs()

    def node_names(self) -> list[str]:
        return self.layout.node_names()

    def program_of(self, node: str) -> str:
        return self.layout.program_of(node)

    def stats_path(self, node: str) -> Path:
        """The stats file a node writes (``<program>.<node>.json`` when composed)."""
        prog = self.program_of(node)
        stem = prog if len(PROGRAMS[prog].nodes) == 1 else f"{prog}.{node}"
        return self.run_dir / "stats" / f"{stem}.json"

    def emulator_command(self) -> list[str]:
        run = self.run_dir
        return emulator_argv(
            f"{self.can_ports[1]}>{self.can_ports[0]}",
            self.mode,
            run / "params.yaml",
            run / "stats" / "emulator.ready",
            [
                "--truth",
                str(run / "stats" / "emulator_truth.npz"),
                *(["--valve", "canopen"] if self.layout.valve == "canopen" else []),
                *[
                    a
                    for k, v in self.node_params.items()
                    if k.startswith("bridge.")
                    for a in ("--set", f"{k}={v}")
                ],
            ],
        )

    def command(self, prog: str) -> list[str]:
        if prog == EMULATOR:
            return self.emulator_command()
        program = PROGRAMS[prog]
        run = self.run_dir
        overrides: dict[str, Any] = {
            "mode": self.mode,
            "stats_file": str(run / "stats" / f"{prog}.json"),
            "diagnostics_period_s": 0.5,
            "plant_sim.autostart": False,
            "recorder.bag_dir": str(run),
            "recorder.git_revision": self.git_rev,
        }
        if self.rig is not None:  # the bus, calibration, trips and watchdogs of the rig
            overrides["state_source"] = "daq_bridge"
            overrides.update(self.rig.bridge)
            overrides["recorder.rig_file"] = str(self.rig.path.resolve())
        elif self.over_can:
            overrides["state_source"] = "daq_bridge"
            overrides["bridge.backend"] = self.layout.valve
            overrides["bridge.interface"] = "udp"
            overrides["bridge.channel"] = f"{self.can_ports[0]}>{self.can_ports[1]}"
        if self.over_can:
            overrides["bridge.autostart"] = False
            overrides["bridge.stop_after_samples"] = round(
                self.params.loop.duration_s * self.params.loop.rate_hz
            )
        overrides.update(self.node_params)
        args = [
            *executable(program.package, program.executable, program.module),
            "--ros-args",
            "-r",
            f"__ns:={NAMESPACE}",
            "--params-file",
            str(run / "params.yaml"),
            "--params-file",
            str(self.root / "config" / "nodes.yaml"),
        ]
        for key, value in overrides.items():
            args += ["-p", f"{key}:={ros_value(value)}"]
        return args

    def start(self) -> None:
        run = self.run_dir
        (run / "logs").mkdir(parents=True, exist_ok=True)
        (run / "stats").mkdir(parents=True, exist_ok=True)
        (run / "params.yaml").write_text(params_yaml(self.params))
        self.git_rev = git_revision(self.root)
        self.monitor = Monitor()
        for prog in self.programs():
            log = open(run / "logs" / f"{prog}.log", "wb")  # noqa: SIM115
            env = dict(self.env)
            prio = process_priority(prog, self.rt_priority)
            if prio:
                env["ELHS_RT_PRIORITY"] = str(prio)
            self.procs[prog] = subprocess.Popen(
                self.command(prog), env=env, stdout=log, stderr=subprocess.STDOUT
            )
            log.close()
            if prog == "recorder":
                self._wait_bag_open(START_TIMEOUT_S)
            if prog == EMULATOR:
                self._wait_file(run / "stats" / "emulator.ready", START_TIMEOUT_S, "the emulator")

    def _wait_file(self, path: Path, timeout_s: float, what: str) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if path.exists():
                return
            self.check_alive()
            time.sleep(0.05)
        raise RuntimeError(f"{what} did not start within {timeout_s:g} s")

    def _wait_bag_open(self, timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if any(self.run_dir.glob("*.mcap")):
                return
            self.check_alive()
            time.sleep(0.05)
        raise RuntimeError("the recorder did not open its bag")

    def check_alive(self) -> None:
        for prog, proc in self.procs.items():
            code = proc.poll()
            if code is not None and prog not in self.exit_codes:
                self.exit_codes[prog] = code
                log = (self.run_dir / "logs" / f"{prog}.log").read_text(errors="replace")
                last = log.strip().splitlines()[-1:] or [""]
                raise RuntimeError(f"{prog} exited early with status {code}: {last[0]}")

    def wait_ready(self, timeout_s: float = 60.0) -> None:
        assert self.monitor is not None
        end = time.monotonic() + timeout_s
        names = self.node_names()
        while time.monotonic() < end:
            self.monitor.spin(0.1)
            self.check_alive()
            ready = all(self.monitor.value(n, "ready") == "true" for n in names)
            if ready and not self.unmatched():
                self.monitor.spin(0.3)  # margin
                return
        missing = [n for n in names if self.monitor.value(n, "ready") != "true"]
        raise RuntimeError(
            f"nodes not ready after {timeout_s} s: {missing}; unmatched: {self.unmatched()}"
        )

    def expected_subscribers(self) -> dict[tuple[str, str], int]:
        """(publishing node, topic) -> readers it must have matched before the start."""
        ns = NAMESPACE
        separate = 1 if self.compose == "none" else 0
        plant_apart = 0 if self.compose == "all" else 1
        plant = self.plant_node
        out = {
            # recorder (, EDO (, controller))
            (plant, f"{ns}/state"): 1 + plant_apart + separate,
            ("controller", f"{ns}/command"): 1 + plant_apart,  # recorder (, plant)
            ("controller", f"{ns}/status"): 1,
            ("edo", f"{ns}/estimate"): 1 + separate,  # recorder (, controller)
        }
        if not self.over_can:
            out[(plant, f"{ns}/truth")] = 1
            if self.mode == "lockstep":
                out[(plant, "/clock")] = 1
        return out

    def unmatched(self) -> list[str]:
        assert self.monitor is not None
        out = []
        for (node, topic), n in self.expected_subscribers().items():
            got = self.monitor.value(node, f"subscribers {topic}")
            if got is None or int(got) < n:
                out.append(f"{topic} ({got}/{n})")
        return out

    def start_plant(self) -> None:
        assert self.monitor is not None
        self._cpu0 = self.cpu_seconds()
        if self.host is not None:
            self.host.watch(self.procs[self.program_of(self.plant_node)].pid)
            self.host.start()
        self.t_started = time.monotonic()
        if self.over_can:  # publish samples, then arm as an operator would
            self.monitor.trigger("daq_bridge/start")
            if self.rig is not None:
                self._confirm_arm()
            self._arm()
        else:
            self.monitor.trigger("plant_sim/start")

    def pre_arm_checks(self) -> tuple[list[str], str]:
        """The pre-arm checks for the operator, one line each: the bridge's (its
        /diagnostics ``pre-arm *``, the checks ``~/arm`` makes) and the controller's
        (ready, running the gains of this run's parameters: the rig file's). Also the
        first failed check of the controller ("" when it passes)."""
        assert self.monitor is not None
        self.monitor.spin(0.6)  # one diagnostics period of the run's nodes
        bridge = self.monitor.health.get(f"{NAMESPACE}/daq_bridge")
        if bridge is None:
            lines = ["daq_bridge: no diagnostics yet"]
        else:
            lines = [f"daq_bridge: {bridge.message}"]
            lines += [
                f"  {k.removeprefix(PRE_ARM_PREFIX)}: {v}"
                for k, v in bridge.values.items()
                if k.startswith(PRE_ARM_PREFIX)
            ]
        want = gains_text(self.params.controller)
        ready = self.monitor.value("controller", "ready") == "true"
        running = self.monitor.value("controller", "gains")
        failed = ""
        if not ready:
            failed = "the controller is not ready (its inputs not all matched)"
        elif running != want:
            failed = f"the controller runs {running!r}, not this run's gains {want!r}"
        shown = f"REFUSED: {failed}" if failed else f"ok: ready, {want}"
        lines.append(f"controller: {shown}")
        return lines, failed

    def _confirm_arm(self) -> None:
        """On a rig the run never arms by itself: the operator confirms in the terminal,
        or gave ``--arm yes`` (``ARM=yes``)."""
        assert self.rig is not None
        print(f"run: rig {self.rig.name} ({self.rig.path}): pre-arm checks", flush=True)
        lines, failed = self.pre_arm_checks()
        for line in lines:
            print(f"run:   {line}", flush=True)
        if failed:
            raise RuntimeError(f"not armed: {failed}")
        if self.arm_policy is ArmPolicy.YES:
            print("run: arming (--arm yes)", flush=True)
            return
        if self.arm_policy is ArmPolicy.ASK and sys.stdin.isatty():
            answer = input("run: arm the valve of this rig? type yes to arm: ")
            if answer.strip() == "yes":
                return
            raise RuntimeError(f"not armed: the operator answered {answer.strip()!r}")
        raise RuntimeError(
            "not armed: a rig arms only when the operator confirms in a terminal or gives "
            "--arm yes (ARM=yes)"
        )

    def _arm(self, timeout_s: float = 5.0) -> None:
        """Arm the bridge; a refusal for stale sensor frames is retried (the bench may
        still be starting), any other refusal ends the run."""
        assert self.monitor is not None
        end = time.monotonic() + timeout_s
        while True:
            try:
                self.monitor.trigger("daq_bridge/arm")
                return
            except TriggerRefusedError as exc:
                refused = Refusal.parse(exc.answer)
                if refused is None or not refused.reason.transient or time.monotonic() > end:
                    raise
                self.monitor.spin(0.1)

    def cpu_seconds(self) -> dict[str, float]:
        """User + system CPU time of each child so far (Linux /proc)."""
        out: dict[str, float] = {}
        tick = os.sysconf("SC_CLK_TCK")
        for prog, proc in self.procs.items():
            try:
                fields = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            out[prog] = (int(fields[11]) + int(fields[12])) / tick
        return out

    def cpu_percent(self) -> dict[str, float]:
        """CPU of each process while the plant was stepping (100 = one core)."""
        wall = self.t_done - self.t_started
        if wall <= 0:
            return {}
        return {
            prog: round(100.0 * (t - self._cpu0.get(prog, 0.0)) / wall, 1)
            for prog, t in self._cpu1.items()
        }

    def wait_done(self, timeout_s: float) -> None:
        assert self.monitor is not None
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            self.monitor.spin(0.05)
            if self.monitor.value(self.plant_node, "done") == "true":
                self.t_done = time.monotonic()
                self._cpu1 = self.cpu_seconds()
                self.stop_host_sampler()
                return
            self.check_alive()
        raise RuntimeError(f"the plant did not finish within {timeout_s:.0f} s")

    def stop_host_sampler(self) -> None:
        """Stop sampling the host; its samples go to ``<run>/host_samples.json``."""
        if self.host is None or not self.host.running:
            return
        self.host.stop()
        path = self.run_dir / "host_samples.json"
        path.write_text(json.dumps(self.host.to_json()) + "\n")

    def host_report(self) -> dict[str, Any]:
        """The run's host steal and its stalls with their causes ({} in lockstep)."""
        path = self.run_dir / "host_samples.json"
        plant_stats = self.stats_path(self.plant_node)
        if self.host is None or not path.exists() or not plant_stats.exists():
            return {}
        samples = json.loads(path.read_text())
        loop_pid = self.procs[self.program_of(self.plant_node)].pid
        plant = json.loads(plant_stats.read_text())
        return host_report(stalls_of(plant), samples, loop_pid, plant.get("command_timeout_s"))

    def kill(self, prog: str, sig: int = signal.SIGKILL) -> None:
        proc = self.procs[prog]
        if proc.poll() is None:
            proc.send_signal(sig)
        self.exit_codes[prog] = proc.wait(timeout=10)

    def stop(self) -> None:
        """SIGINT the plant, the control nodes, then (drained) the recorder."""
        order = [p for p in self.programs() if p != "recorder"][::-1]
        for prog in order:
            self._interrupt(prog)
        self._drain_recorder(5.0)
        self._interrupt("recorder", timeout_s=30.0)
        if self.monitor is not None:
            self.monitor.close()
            self.monitor = None

    def _interrupt(self, prog: str, timeout_s: float = 10.0) -> None:
        proc = self.procs.get(prog)
        if proc is None or prog in self.exit_codes:
            return
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            self.exit_codes[prog] = proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
            self.exit_codes[prog] = -9

    def _drain_recorder(self, timeout_s: float) -> None:
        """Wait until the recorder reports as many messages as the publishers sent."""
        if self.monitor is None:
            return
        sent = self.sent_counts()
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            self.monitor.spin(0.1)
            ok = True
            for topic, n in sent.items():
                if topic == "/diagnostics":
                    continue
                got = self.monitor.value("recorder", f"recorded {topic}")
                if got is None or int(got) < n:
                    ok = False
            if ok:
                return

    def sent_counts(self) -> dict[str, int]:
        sent: dict[str, int] = {}
        for f in (self.run_dir / "stats").glob("*.json"):
            if f.stem.startswith("recorder"):
                continue
            for topic, n in json.loads(f.read_text()).get("sent", {}).items():
                sent[topic] = sent.get(topic, 0) + int(n)
        return sent

    def kill_all(self) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=5)
        if self.monitor is not None:
            self.monitor.close()
            self.monitor = None


def timing_stats(plant_stats: Path) -> dict[str, Any]:
    """Loop timing of a run from the plant's stats file (real time; lockstep: rate only)."""
    if not plant_stats.exists():
        return {}
    s = json.loads(plant_stats.read_text())
    c = s.get("counters", {})
    steps = int(c.get("steps", 0))
    out: dict[str, Any] = {"steps": steps}
    wall = float(s.get("wall_time_s") or 0.0)
    if wall > 0 and steps:
        out["loop_rate_hz"] = steps / wall
        paused = float(s.get("paused_s") or 0.0)  # the stalls the simulator paused over
        if paused:
            out["paused_s"] = paused
            out["loop_rate_running_hz"] = steps / (wall - paused) if wall > paused else None
    if steps:
        out["fresh_command_ratio"] = int(c.get("fresh_command_steps", 0)) / steps
        out["stale_command_steps"] = int(c.get("stale_command_steps", 0))
        out["timeout_steps"] = int(c.get("timeout_steps", 0))
    periods = s.get("periods_us") or []
    if periods:
        out["loop_period_us_p50"] = percentile(periods, 50)
        out["loop_period_us_p99"] = percentile(periods, 99)
        out["loop_period_us_max"] = max(periods)
    lat = s.get("latencies_us") or []
    if lat:
        out["state_to_command_latency_us_p50"] = percentile(lat, 50)
        out["state_to_command_latency_us_p99"] = percentile(lat, 99)
        out["state_to_command_latency_us_max"] = max(lat)
        out["latency_samples"] = len(lat)
    return out


def ros_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return value if value else "''"
    return repr(value)


def resolve_gain_set(args: argparse.Namespace) -> GainSet | None:
    """The gain set of this run (:func:`elhs_lab.comparison.experiments.choose_gain_set`)."""
    return choose_gain_set(args.gains, args.preset, bool(args.params))


def build_params(args: argparse.Namespace, rig: Rig | None = None) -> SuiteParams:
    """The preset's file (or ``--params``), the gain set's values for the controller,
    then ``--set``: the run's complete parameter set. On a rig: the rig file's model,
    limits and gains (:func:`elhs_core.rig.rig_params`), then ``--set``."""
    if rig is not None:
        if args.gains or args.params:
            flag = "--gains" if args.gains else "--params"
            raise ParameterError(flag, args.gains or args.params, "not with a rig: the rig file's")
        run = {
            "controller.name": args.controller or rig.controller,
            "trajectory.name": args.trajectory,
            "loop.duration_s": args.duration,
            **parse_set(args.set),
        }
        return rig_params(rig, run)
    root = workspace_root()
    path = Path(args.params) if args.params else root / "config" / f"{args.preset}.yaml"
    mapping = load_params_file(path)
    mapping["preset"] = args.preset if not args.params else mapping.get("preset", args.preset)
    mapping["controller.name"] = args.controller or default_controller(args.trajectory)
    mapping["trajectory.name"] = args.trajectory
    mapping["loop.duration_s"] = args.duration
    gain_set = resolve_gain_set(args)
    if gain_set is not None:
        mapping.update(
            gain_values(
                str(mapping["controller.name"]),
                gain_set,
                str(mapping["preset"]),
                root / TUNED_GAINS_FILE,
            )
        )
    mapping.update(parse_set(args.set))
    return from_mapping(mapping)


def gains_line(args: argparse.Namespace, params: SuiteParams, rig: Rig | None = None) -> str:
    """Which gains the run uses, for the operator."""
    if rig is not None:
        return f"of the rig file {rig.path} ({params.controller.name})"
    gain_set = resolve_gain_set(args)
    name = params.controller.name
    if gain_set is None:
        return f"gains of {args.params}"
    if gain_set is GainSet.PAPER:
        return f"paper ({params.preset} preset's values for {name})"
    if not gain_values(name, gain_set, params.preset, workspace_root() / TUNED_GAINS_FILE):
        return f"tuned: none for {name} in {TUNED_GAINS_FILE}, the preset's values"
    return f"tuned ({TUNED_GAINS_FILE}, {name})"


class ExitStatus(enum.IntEnum):
    """A run's exit status (docs/safety.md); commissioning uses the first three."""

    OK = 0
    FAILED = 1
    BAD_PARAMETER = 2
    DIVERGED = 3
    SAFETY = 4
    INTRUDER = 5


EXIT_OK, EXIT_FAILED, EXIT_BAD_PARAMETER, EXIT_DIVERGED, EXIT_SAFETY, EXIT_INTRUDER = ExitStatus


class OneLineParser(argparse.ArgumentParser):
    """Option errors as one line (no usage block), exit 2."""

    def error(self, message: str) -> NoReturn:
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_PARAMETER)


def exit_reasons(summary: dict[str, Any], mode: str) -> list[tuple[int, str]]:
    """(status, reason) of everything wrong with a run, from its summary."""
    out: list[tuple[int, str]] = []
    for prog, code in (summary.get("exit_codes") or {}).items():
        if code is None or code == 0:
            continue
        if code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = f"signal {-code}"
            out.append((EXIT_FAILED, f"{prog} was killed by {name}"))
        else:
            out.append((EXIT_FAILED, f"{prog} exited with status {code}"))
    if summary.get("error"):
        out.append((EXIT_FAILED, str(summary["error"])))
    if mode == "lockstep" and summary.get("missing_messages"):
        out.append((EXIT_FAILED, f"{summary['missing_messages']} messages missing from the bag"))
    foreign = summary.get("foreign_publishers") or {}
    if foreign:
        names = "; ".join(f"{t}: {', '.join(n)}" for t, n in sorted(foreign.items()))
        out.append((EXIT_INTRUDER, f"foreign publishers ({names})"))
    if (summary.get("metrics") or {}).get("diverged"):
        out.append((EXIT_DIVERGED, "the run diverged"))
    plant = summary.get("plant") or {}
    events = {
        "safe-command steps of the valve": int(plant.get("safe_command_steps", 0))
        - int(plant.get("startup_safe_steps", 0)),
        "command timeouts": int(plant.get("timeout_steps", 0)),
        "refused commands": sum(
            int(plant.get(k, 0))
            for k in ("future_commands", "old_commands", "foreign_commands", "malformed_commands")
        ),
        "invalid commands": int(plant.get("invalid_commands", 0)),
        "faults latched by the bridge": int(plant.get("faults_latched", 0)),
    }
    ctl = summary.get("controller_counters") or {}
    events["safe commands of the controller"] = int(ctl.get("safe_commands", 0))
    said = [f"{n} {what}" for what, n in events.items() if n > 0]
    if said:
        out.append((EXIT_SAFETY, "safety events: " + ", ".join(said)))
    own = [st for st in suite_stalls(summary) if st["beyond_timeout"]]
    if own:
        longest = max(own, key=lambda st: st["duration_ms"])
        out.append(
            (
                EXIT_SAFETY,
                f"the suite stalled the loop {len(own)} time(s) for longer than the command "
                f"timeout (a DAQ would have applied its safe command): the longest "
                f"{longest['duration_ms']:.0f} ms at sample {longest['at_seq']}, "
                f"{longest['cause']}",
            )
        )
    return out


def suite_stalls(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """The stalls of the loop that the host's steal does not explain."""
    stalls = (summary.get("host") or {}).get("stalls", [])
    return [st for st in stalls if st["cause"] != StallCause.HOST.value]


def host_notes(summary: dict[str, Any]) -> list[str]:
    """The host's stalls longer than the command timeout (a DAQ on a rig would have
    applied its safe command), for the operator: not an exit reason."""
    host = summary.get("host") or {}
    stalls = [
        st
        for st in host.get("stalls", [])
        if st["cause"] == StallCause.HOST.value and st["beyond_timeout"]
    ]
    if not stalls:
        return []
    longest = max(stalls, key=lambda st: st["duration_ms"])
    return [
        f"the host stalled the loop {len(stalls)} time(s) (steal time: the hypervisor did not "
        f"run this PC, not a fault of the suite), the longest {longest['duration_ms']:.0f} ms "
        f"with {longest['steal_ms']:.0f} ms of steal at sample {longest['at_seq']}; the "
        f"simulated cylinder paused with it; host steal over the run "
        f"{1e3 * host['steal_s']:.0f} ms"
    ]


def make_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="elhs_bringup.run", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--controller",
        choices=CONTROLLER_NAMES,
        help="default: gismc_ppc; pid on the excitation trajectory",
    )
    parser.add_argument("--trajectory", default="sine", choices=TRAJECTORY_NAMES)
    parser.add_argument("--duration", type=float, default=10.0, help="seconds of sim time")
    parser.add_argument(
        "--mode", choices=MODES, help="default: lockstep; realtime with --plant rig"
    )
    parser.add_argument("--preset", default="bench", choices=PRESETS)
    parser.add_argument("--params", help="core parameter file (default config/<preset>.yaml)")
    parser.add_argument(
        "--gains",
        help="tuned (config/tuned_gains.yaml) or paper (the preset's values, Table 2); "
        "default: paper with --preset paper, else tuned; with --params: the file's",
    )
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--node-set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument(
        "--compose",
        choices=COMPOSE,
        help="none: a process per node; control: EDO + controller in one; all: plant or "
        "bridge + EDO + controller in one, direct hand-over (default: all in realtime, "
        "none in lockstep)",
    )
    parser.add_argument(
        "--plant",
        default="sim",
        choices=PLANT_NAMES,
        help="sim: plant_sim; emulator (or can): the bench emulator behind CAN frames and "
        "daq_bridge; canopen: the same with the CiA 408 valve; rig: the bridge on the bus "
        "of --rig FILE, nothing else (realtime only)",
    )
    parser.add_argument("--rig", help="the rig file of --plant rig (config/rigs/example.yaml)")
    parser.add_argument(
        "--arm",
        default=ArmPolicy.ASK.value,
        choices=(ArmPolicy.ASK.value, ArmPolicy.YES.value),
        help="on a rig: ask (the operator confirms in the terminal; the default) or yes "
        "(arm after the pre-arm checks without asking)",
    )
    parser.add_argument(
        "--rt-priority",
        type=int,
        default=None,
        help="SCHED_FIFO priority (1-99) of plant and control nodes, 0: normal priority "
        f"(default: {DEFAULT_RT_PRIORITY} in realtime with --compose all when permitted, "
        "else 0)",
    )
    parser.add_argument("--out", default="runs", help="parent of the run folder")
    parser.add_argument("--quiet", action="store_true")
    return parser


def check_rig_bus(rig: Rig) -> None:
    """Open and close the rig's CAN interface: one that cannot be opened (a missing
    adapter, `can0` down, a wrong channel) is a bad rig file field, refused at start."""
    from elhs_daq_bridge.udp_bus import open_bus

    interface, channel = str(rig.bridge["bridge.interface"]), str(rig.bridge["bridge.channel"])
    try:
        bus = open_bus(interface, channel)
    except Exception as exc:  # any interface error: missing device, permission, port in use
        raise ParameterError(
            "bridge.interface",
            f"{interface}:{channel}",
            f"cannot be opened ({rig.path}): {exc}",
        ) from exc
    bus.shutdown()


def run(args: argparse.Namespace) -> tuple[int, dict[str, Any]]:
    from elhs_lab.analysis.summary import format_summary, summarize

    if args.mode is None:
        args.mode = "realtime" if args.plant == "rig" else "lockstep"
    layout = layout_for(args.plant, args.compose, args.mode)  # before anything starts
    if (layout.plant is PlantKind.RIG) != bool(args.rig):
        raise ParameterError(
            "--rig",
            args.rig or "",
            "a rig file is needed with --plant rig"
            if args.rig is None
            else "given with --plant rig only",
        )
    rig = load_rig(Path(args.rig)) if args.rig else None
    params = build_params(args, rig)
    node_params = parse_set(args.node_set)
    check_node_overrides(node_params)  # before anything starts: exit 2, no run folder
    if rig is not None:
        check_rig_bus(rig)  # the same: the file first, then its bus
    compose = layout.compose
    rt_priority, rt_note = resolve_rt_priority(args.rt_priority, args.mode, compose)
    run_dir = Path(args.out) / run_folder_name(params.controller.name, params.trajectory.name)
    n = 1
    while run_dir.exists():  # two runs in the same second
        n += 1
        run_dir = run_dir.with_name(f"{run_dir.name.rsplit('.', 1)[0]}.{n}")
    suite = Suite(
        params,
        run_dir,
        args.mode,
        compose,
        node_params,
        rt_priority=rt_priority,
        plant=args.plant,
        rig=rig,
        arm=ArmPolicy(args.arm),
    )
    gains = gains_line(args, params, rig)
    if not args.quiet:
        print(
            f"run: {params.controller.name} on {params.trajectory.name}, "
            f"{params.loop.duration_s:g} s, {args.mode}, preset {params.preset}, "
            f"gains {gains} -> {run_dir}/",
            flush=True,
        )
    if rt_note:
        print(f"run: note: {rt_note}", flush=True)
    stop = [False]

    def _on_signal(signum: int, frame: Any) -> None:
        stop[0] = True
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, _on_signal)
    error = ""
    try:
        suite.start()
        suite.wait_ready()
        suite.start_plant()
        suite.wait_done(max(60.0, 20.0 * params.loop.duration_s))
    except KeyboardInterrupt:
        error = "interrupted"
    except RuntimeError as exc:
        error = str(exc)
    finally:
        suite.stop_host_sampler()
        try:
            suite.stop()
        except KeyboardInterrupt:
            suite.kill_all()
        signal.signal(signal.SIGTERM, old)
    extra = {
        "exit_codes": suite.exit_codes,
        "wall_time_s": (suite.t_done - suite.t_started) if suite.t_done else None,
        "error": error or None,
        "composed": suite.compose,
        "rt_priority": rt_priority,
        "recorder_rt_priority": recorder_priority(rt_priority),
        "cpu_percent": suite.cpu_percent() if suite.t_done else {},
        "timing": timing_stats(suite.stats_path(suite.plant_node)),
        "host": suite.host_report(),
        "plant_kind": args.plant,
        "gains": gains,
        "rig": {"name": rig.name, "file": str(rig.path)} if rig is not None else None,
    }
    summary = summarize(run_dir, extra)
    reasons = exit_reasons(summary, args.mode)
    status = max((code for code, _ in reasons), default=EXIT_OK)
    summary["exit_status"] = status
    summary["exit_reasons"] = [why for _, why in reasons]
    summary["notes"] = host_notes(summary)
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if not args.quiet:
        print(format_summary(summary))
    for note in summary["notes"]:
        print(f"run: note: {note}", flush=True)
    if reasons:
        print(f"run: FAILED ({status}): " + "; ".join(why for _, why in reasons), file=sys.stderr)
    return status, summary


def main(argv: Sequence[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        code, _ = run(args)
    except ParameterError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_PARAMETER
    return code


if __name__ == "__main__":
    sys.exit(main())
