"""Lockstep runs of the whole suite (four processes) against the offline core.

For each controller of elhs_core.params.CONTROLLER_NAMES: a 2 s lockstep run with
``python -m elhs_bringup.run``; the recorded command and state streams must equal the
offline runner's (elhs_core.runner.run_closed_loop, same parameter file) sample for
sample, bit for bit: the nodes do the same float64 operations in the same order
(the measurement crosses DDS as float64, t = seq / rate is computed the same way,
the EDO gets the command of the previous sample, the plant steps with it). Where
the offline run stops early (a law that diverges: the runner stops at |e| > 50 mm)
the comparison covers the samples it has. Two runs with the same parameters give
bit-identical recorded state and command messages, stamps included (the second with
EDO and controller composed in one process).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from suite_util import decode_bag, run_suite

from elhs_bringup.run import make_parser
from elhs_core.paramfile import load_params_file
from elhs_core.params import CONTROLLER_NAMES, default_controller, flatten, from_mapping, to_mapping
from elhs_core.runner import run_closed_loop
from elhs_lab.comparison.experiments import TUNED_GAINS_FILE, load_tuned_gains

ROOT = Path(__file__).resolve().parents[2]

DURATION = "2"
_runs: dict[str, tuple[Path, dict[str, Any]]] = {}


def _run(
    env: dict[str, str], out: Path, controller: str, *extra: str
) -> tuple[Path, dict[str, Any]]:
    code, run_dir, summary, text = run_suite(
        env, out, ["--controller", controller, "--duration", DURATION, "--quiet", *extra]
    )
    assert code == 0, text
    return run_dir, summary


@pytest.mark.parametrize("controller", CONTROLLER_NAMES)
def test_lockstep_matches_offline_core(
    controller: str, ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    run_dir, summary = _run(ros_child_env, tmp_path, controller)
    _runs[controller] = (run_dir, summary)
    assert summary["missing_messages"] == 0
    assert summary["state_seq_gaps"] == 0 and summary["command_seq_gaps"] == 0
    assert summary["samples"] == 2000

    params = from_mapping(load_params_file(run_dir / "params.yaml"))
    assert params.controller.name == controller
    # make run's default gains: the tuned ones where the tuning covers the controller
    tuned = load_tuned_gains(ROOT / TUNED_GAINS_FILE).get(controller, {})
    assert summary["gains"].startswith("tuned"), summary["gains"]
    flat = flatten(to_mapping(params))
    assert all(flat[k] == v for k, v in tuned.items()), (tuned, flat)
    offline = run_closed_loop(params)
    n = len(offline.series["t_s"])

    msgs = decode_bag(run_dir)
    commands = {m.state_seq: m.voltage_v for m in msgs["/elhs/command"]}
    states = {m.seq: m.position_m for m in msgs["/elhs/state"]}
    assert sorted(commands) == list(range(2000))
    ros_u = np.array([commands[k] for k in range(n)])
    ros_x = np.array([states[k] for k in range(n)])
    assert np.array_equal(ros_x, offline.series["position_m"]), "state stream differs"
    mismatch = np.flatnonzero(ros_u != offline.series["command_v"])
    assert mismatch.size == 0, f"first differing command at sample {mismatch[:1]}"
    if not offline.metrics.diverged:
        assert math.isclose(
            summary["metrics"]["rmse_mm"], offline.metrics.rmse_m * 1e3, rel_tol=1e-12
        )


def _streams(run_dir: Path) -> dict[str, list[bytes]]:
    from elhs_lab.analysis.summary import BagSeries

    raw = BagSeries(run_dir).raw
    return {t: raw[t] for t in ("/elhs/state", "/elhs/command", "/elhs/truth", "/clock")}


def test_lockstep_is_deterministic(ros_child_env: dict[str, str], tmp_path: Path) -> None:
    # what make run uses
    controller = default_controller(make_parser().get_default("trajectory"))
    first = _runs.get(controller)
    if first is None:
        first = _run(ros_child_env, tmp_path / "a", controller)
    # the second run composes EDO and controller in one process: same streams
    second = _run(ros_child_env, tmp_path / "b", controller, "--compose", "control")
    a, b = _streams(first[0]), _streams(second[0])
    for topic in a:
        # each topic's messages in order of arrival, as CDR bytes (stamps included)
        assert len(a[topic]) == len(b[topic]) == 2000, topic
        assert a[topic] == b[topic], f"{topic} differs between two lockstep runs"
    assert first[1]["metrics"] == second[1]["metrics"]
