"""Re-running the core on what a bench recorded: ``elhs-analyze verify`` and ``rerun``.

Open loop: the recorded ``state`` stream (with ``valve_command_v``, the command the
valve really applied) goes through the core's estimator (Levant differentiator and
EDO) and controller exactly as the EDO and controller nodes feed them: the same
sample gate per consumer, the same admission, ``t = seq / loop.rate_hz``, the load
pressure ``p1 - p2``. With the bag's own parameters a lockstep bag must give back the
recorded command bit for bit (``verify``: a check of the nodes against the core).
With another controller or other gains (``rerun --controller X --set K=V``) it tells
what that controller would have commanded on the same sensor data.

Closed loop (``rerun ... --closed-loop``): the offline simulator
(:func:`elhs_core.runner.run_closed_loop`) from the run's initial position and
parameters with the new controller, for "what if" questions; the report marks that
run SIMULATED.
"""

from __future__ import annotations

import argparse
import html
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from elhs_core.assembly import make_controller, make_estimator
from elhs_core.controllers.base import FLAG_INVALID_STATE, FLAG_SATURATED, FLAG_STALE_STATE
from elhs_core.errors import ParameterError
from elhs_core.node_params import CommonNodeParams
from elhs_core.observer import EdoState
from elhs_core.paramfile import parse_set
from elhs_core.params import SuiteParams, flatten, from_mapping
from elhs_core.sample_gate import Admission, SampleGate
from elhs_lab.analysis.analyze import analyze_run, load_run, report, write_json
from elhs_lab.analysis.run import Run
from elhs_lab.bags.table import BagError
from elhs_lab.comparison.experiments import (
    GAIN_SETS,
    TUNED_GAINS_FILE,
    GainSet,
    choose_gain_set,
    gain_values,
)

__all__ = ["OpenLoop", "main", "open_loop", "simulate", "verify"]

F64 = npt.NDArray[np.float64]
_NAN_EDO = EdoState(math.nan, math.nan, math.nan, math.nan, math.nan)


@dataclass
class OpenLoop:
    """Per re-computed command: the state seq, the command and the controller flags."""

    seq: npt.NDArray[np.int64]
    command_v: F64
    flags: npt.NDArray[np.int64]
    estimates: dict[str, F64]  # per seq of ``estimate_seq``
    estimate_seq: npt.NDArray[np.int64]


def open_loop(run: Run, params: SuiteParams) -> OpenLoop:
    """The commands the core computes from the recorded states with ``params``."""
    state = run.streams.get("state")
    if state is None:
        raise BagError(run.path, "no CylinderState messages: nothing to re-run")
    common = CommonNodeParams()
    dt_s = params.loop.period_s
    estimator = make_estimator(params)
    controller = make_controller(params)
    gate_edo = SampleGate.for_params(params, common.seq_window, common.seq_resync_samples)
    gate_ctl = SampleGate.for_params(params, common.seq_window, common.seq_resync_samples)
    cols = {k: state.col(k) for k in ("seq", "position_m", "p1_pa", "p2_pa", "flags")}
    supply = state.col("supply_pressure_pa")
    valve = state.col("valve_command_v")
    # states in the order received; the controller's stale-state commands (real time)
    # after the state they repeat, before the next one
    events: list[tuple[int, int, int]] = [(i, 0, i) for i in range(state.count)]
    status = run.streams.get("status")
    if status is not None and run.mode == "realtime":
        sf = status.col("flags").astype(np.int64)
        first = {int(q): i for i, q in reversed(list(enumerate(cols["seq"].tolist())))}
        for j in np.flatnonzero(sf & FLAG_STALE_STATE).tolist():
            at = first.get(int(status.col("state_seq")[j]))
            if at is not None:
                events.append((at, 1, j))
    events.sort()
    seqs: list[int] = []
    cmds: list[float] = []
    flags: list[int] = []
    est_seq: list[int] = []
    est_rows: list[tuple[float, ...]] = []
    last: tuple[int, float, float] | None = None
    for _, kind, i in events:
        if kind == 1:
            if last is None:
                continue
            lseq, lpos, lpl = last
            out = controller.compute(lseq * dt_s, lpos, lpl, 0.0, 0.0, _NAN_EDO, FLAG_STALE_STATE)
            seqs.append(lseq)
            cmds.append(out.command_v)
            flags.append(out.flags)
            continue
        seq = int(cols["seq"][i])
        pos = float(cols["position_m"][i])
        p1, p2 = float(cols["p1_pa"][i]), float(cols["p2_pa"][i])
        fl = int(cols["flags"][i])
        sup = float(supply[i])
        pl = p1 - p2
        verdict = gate_edo.admit(seq, pos, p1, p2, sup, fl, True)
        est = None
        if verdict is Admission.UNSAFE:
            est = estimator.invalid()
        elif verdict is Admission.USE:
            est = estimator.update(pos, pl, float(valve[i]))
        if est is not None:
            e = est.edo
            est_seq.append(seq)
            est_rows.append(
                (e.position_m, e.velocity_m_s, e.acceleration_m_s2, e.disturbance_m_s3,
                 est.diff_velocity_m_s, est.diff_acceleration_m_s2)
            )  # fmt: skip
        cverdict = gate_ctl.admit(seq, pos, p1, p2, sup, fl, True)
        if cverdict is Admission.DROP:
            continue
        last = (seq, pos, pl)
        if cverdict is Admission.UNSAFE:
            out = controller.compute(seq * dt_s, pos, pl, 0.0, 0.0, _NAN_EDO, FLAG_INVALID_STATE)
        elif est is None:
            continue  # the EDO dropped this sample: no estimate, no command
        else:
            out = controller.compute(
                seq * dt_s,
                pos,
                pl,
                est.diff_velocity_m_s,
                est.diff_acceleration_m_s2,
                est.edo,
                0 if est.valid else FLAG_INVALID_STATE,
            )
        seqs.append(seq)
        cmds.append(out.command_v)
        flags.append(out.flags)
    names = ("position_m", "velocity_m_s", "acceleration_m_s2", "disturbance_m_s3",
             "diff_velocity_m_s", "diff_acceleration_m_s2")  # fmt: skip
    arr = np.array(est_rows, dtype=np.float64).reshape(-1, len(names))
    return OpenLoop(
        np.array(seqs, dtype=np.int64),
        np.array(cmds, dtype=np.float64),
        np.array(flags, dtype=np.int64),
        {n: arr[:, k] for k, n in enumerate(names)},
        np.array(est_seq, dtype=np.int64),
    )


def _first(keys: npt.NDArray[Any], values: F64) -> dict[int, float]:
    out: dict[int, float] = {}
    for k, v in zip(keys.tolist(), values.tolist(), strict=True):
        out.setdefault(int(k), v)
    return out


def _bits(x: float) -> int:
    return int(np.float64(x).view(np.int64))


def verify(run: Run) -> dict[str, Any]:
    """Re-run with the bag's parameters; compare command (and estimate) bit for bit."""
    ol = open_loop(run, run.params)
    cmd_topic = run.streams.get("command")
    if cmd_topic is None:
        raise BagError(run.path, "no ValveCommand messages: nothing to verify against")
    recorded = _first(cmd_topic.col("state_seq"), cmd_topic.col("voltage_v").astype(np.float64))
    rerun = _first(ol.seq, ol.command_v)
    common = sorted(set(recorded) & set(rerun))
    diffs = [s for s in common if _bits(recorded[s]) != _bits(rerun[s])]
    max_abs = max((abs(recorded[s] - rerun[s]) for s in diffs), default=0.0)
    out: dict[str, Any] = {
        "bag": str(run.path),
        "mode": run.mode,
        "compared": len(common),
        "recorded_only": len(set(recorded) - set(rerun)),
        "rerun_only": len(set(rerun) - set(recorded)),
        "differing": len(diffs),
        "max_abs_diff_v": max_abs,
        "bit_identical": bool(common) and not diffs,
    }
    if diffs:
        s = diffs[0]
        out["first_difference"] = {"seq": s, "recorded_v": recorded[s], "rerun_v": rerun[s]}
    est = run.streams.get("estimate")
    if est is not None:
        differing = 0
        for name in ("disturbance_m_s3", "diff_velocity_m_s", "velocity_m_s"):
            rec = _first(est.col("state_seq"), est.col(name).astype(np.float64))
            new = _first(ol.estimate_seq, ol.estimates[name])
            differing += sum(1 for k in set(rec) & set(new) if _bits(rec[k]) != _bits(new[k]))
        out["estimate_fields_differing"] = differing
    return out


def simulate(run: Run, params: SuiteParams) -> Run:
    """Closed loop against the simulator from the run's initial position: a SIMULATED Run."""
    from elhs_core.runner import run_closed_loop

    mapping = flatten(_tree_of(params))
    pos = run.series.get("state.position_m")
    if pos is not None and pos.size and math.isfinite(float(pos[0])):
        mapping["plant.initial_position_m"] = float(pos[0])
    duration = float(run.series["t_s"][-1] + params.loop.period_s) if run.series["t_s"].size else 1
    mapping["loop.duration_s"] = duration
    p = from_mapping(mapping)
    res = run_closed_loop(p)
    r = res.series
    series = {
        "t_s": r["t_s"],
        "seq": np.arange(r["t_s"].size, dtype=np.float64),
        "status.reference_m": r["reference_m"],
        "status.error_m": r["error_m"],
        "status.ppf_upper_m": r["ppf_upper_m"],
        "status.ppf_lower_m": r["ppf_lower_m"],
        "status.command_v": r["command_v"],
        "status.command_unsaturated_v": r["command_unsaturated_v"],
        "status.flags": r["flags"],
        "state.position_m": r["position_m"],
        "state.p1_pa": r["p1_pa"],
        "state.p2_pa": r["p2_pa"],
        "estimate.disturbance_m_s3": r["disturbance_est_m_s3"],
    }
    meta = {
        "controller": p.controller.name,
        "trajectory": p.trajectory.name,
        "preset": p.preset,
        "mode": "simulated",
        "git_revision": run.meta.get("git_revision", ""),
    }
    label = f"{p.controller.name} (simulated from {run.path.name})"
    sim = Run(run.path, label, meta, p, _tree_of(p), series, simulated=True)
    sim.notes.append(
        "SIMULATED: offline closed loop from the recorded run's initial position and "
        "parameters, not a measurement"
    )
    return sim


def _tree_of(params: SuiteParams) -> dict[str, Any]:
    from elhs_core.params import to_mapping

    tree: dict[str, Any] = {"preset": params.preset}
    tree.update({k: v for k, v in to_mapping(params).items() if k != "preset"})
    return tree


def _command_metrics(t: F64, u: F64, flags: npt.NDArray[np.int64], dt_s: float) -> dict[str, Any]:
    ok = np.isfinite(u)
    uu = u[ok]
    return {
        "control_effort_v": float(np.sqrt(np.mean(uu * uu))) if uu.size else None,
        "chattering_v": float(np.sum(np.abs(np.diff(uu)))) if uu.size > 1 else 0.0,
        "time_saturated_s": float(np.count_nonzero(flags & FLAG_SATURATED) * dt_s),
        "samples": int(u.size),
    }


def _apply_gains(mapping: dict[str, Any], args: argparse.Namespace, recorded: str) -> str:
    """Put the re-run's controller on its gain set (``--gains``; default: the recorded
    gains for the recorded controller, else the preset's default set, as ``make run``);
    what it used, for the operator."""
    name = str(mapping["controller.name"])
    preset = str(mapping.get("preset", "bench"))
    choice = args.gains or ("recorded" if name == recorded else None)
    if choice == "recorded":
        return f"recorded in the bag ({name})"
    gain_set = choose_gain_set(choice, preset, from_file=False)
    assert gain_set is not None
    values = gain_values(name, gain_set, preset, TUNED_GAINS_FILE)
    mapping.update(values)
    if gain_set is GainSet.TUNED and not values:
        return f"tuned: none for {name} in {TUNED_GAINS_FILE}, the preset's values"
    return f"{gain_set.value} ({name})"


def _rerun(args: argparse.Namespace) -> int:
    run = load_run(args.bag)
    analyze_run(run)
    mapping = flatten(_tree_of(run.params))
    if args.controller:
        mapping["controller.name"] = args.controller
    gains = _apply_gains(mapping, args, run.params.controller.name)
    mapping.update(parse_set(args.set))
    params = from_mapping(mapping)
    print(f"rerun: gains {gains}")
    ol = open_loop(run, params)
    cmd = run.streams.get("command")
    dt_s = run.params.loop.period_s
    seq = np.unique(ol.seq)
    new = _first(ol.seq, ol.command_v)
    new_flags = _first(ol.seq, ol.flags.astype(np.float64))
    u_new = np.array([new[int(k)] for k in seq])
    f_new = np.array([int(new_flags[int(k)]) for k in seq], dtype=np.int64)
    if cmd is not None:
        rec = _first(cmd.col("state_seq"), cmd.col("voltage_v").astype(np.float64))
        u_rec = np.array([rec.get(int(k), math.nan) for k in seq])
    else:
        u_rec = np.full(seq.size, math.nan)
    rec_flags = run.series.get("status.flags")
    f_rec = np.zeros(seq.size, dtype=np.int64)
    if rec_flags is not None:
        idx = np.searchsorted(run.series["seq"], seq).clip(0, rec_flags.size - 1)
        f_rec = np.nan_to_num(rec_flags[idx]).astype(np.int64)
    t = seq.astype(np.float64) * dt_s
    d = u_new - u_rec
    d = d[np.isfinite(d)]
    rec_label = f"recorded ({run.controller})"
    new_label = f"re-run ({params.controller.name})"
    rec_metrics = _command_metrics(t, u_rec, f_rec, dt_s)
    new_metrics = _command_metrics(t, u_new, f_new, dt_s)
    summary: dict[str, Any] = {
        "bag": str(run.path),
        "controller": params.controller.name,
        "overrides": dict(parse_set(args.set)),
        "recorded": rec_metrics,
        "rerun": new_metrics,
        "difference_rms_v": float(np.sqrt(np.mean(d * d))) if d.size else None,
        "difference_max_abs_v": float(np.max(np.abs(d))) if d.size else None,
    }
    from elhs_lab.analysis import figures

    png = figures.compare_page(
        t, u_rec, u_new, f"open loop on the recorded states of {run.path.name}",
        (rec_label, new_label),
    )  # fmt: skip
    out = args.out or ((run.path if run.path.is_dir() else run.path.parent) / "rerun")
    out.mkdir(parents=True, exist_ok=True)
    (out / "open_loop.png").write_bytes(png)
    write_json(out / "open_loop.json", summary)
    runs = [run]
    if args.closed_loop:
        runs.append(simulate(run, params))
    from elhs_lab.analysis.report import img_tag, kv_table

    rows = {f"{rec_label} {k}": v for k, v in summary["recorded"].items()} | {
        f"{new_label} {k}": v for k, v in summary["rerun"].items()
    }
    rows["difference RMS (V)"] = summary["difference_rms_v"]
    rows["difference max |.| (V)"] = summary["difference_max_abs_v"]
    extra = (
        "<h2>Open loop: what the re-run controller would have commanded</h2>"
        f"<p>{html.escape(new_label)} fed with the recorded states of {html.escape(str(run.path))}"
        f" (overrides: {html.escape(str(summary['overrides']) or '-')}). The plant did not "
        "see this command: the error below is the recorded one.</p>"
        f"{kv_table(rows)}{img_tag(png, 'open-loop command')}"
    )
    path = report(runs, out, title=f"re-run of {run.path.name}", extra=extra)
    print(
        f"rerun: {new_label} on {rec_metrics['samples']} recorded states; command "
        f"difference RMS {summary['difference_rms_v']} V, max {summary['difference_max_abs_v']} V"
    )
    if args.closed_loop:
        m = runs[1].results["metrics"]
        print(f"closed loop (SIMULATED): RMSE {m.get('rmse_mm')} mm, diverged {m.get('diverged')}")
    print(path)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="elhs-analyze", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    ver = sub.add_parser("verify", help="re-run with the bag's parameters: bit for bit?")
    ver.add_argument("bag", type=Path)
    ver.add_argument("--json", type=Path, help="also write the result here")
    rer = sub.add_parser("rerun", help="what another controller or gains would have commanded")
    rer.add_argument("bag", type=Path)
    rer.add_argument("--controller", help="controller.name (default: the recorded one)")
    rer.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    rer.add_argument(
        "--gains",
        choices=("recorded", *GAIN_SETS),
        help="recorded (the bag's), tuned (config/tuned_gains.yaml) or paper (the preset's); "
        "default: recorded for the recorded controller, else as make run",
    )
    rer.add_argument("--closed-loop", action="store_true", help="also simulate it closed loop")
    rer.add_argument("--out", type=Path, help="output folder (default: BAG/rerun)")
    args = parser.parse_args(argv)
    try:
        if args.command == "rerun":
            return _rerun(args)
        run = load_run(args.bag)
        result = verify(run)
    except BagError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ParameterError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        write_json(args.json, result)
    if result["bit_identical"]:
        print(
            f"verify: {result['compared']} commands re-computed by the core, all bit-identical "
            f"to the recorded ones ({run.path})"
        )
        return 0
    first = result.get("first_difference", {})
    print(
        f"verify: {result['differing']} of {result['compared']} commands differ "
        f"(max |diff| {result['max_abs_diff_v']:.3g} V; first at seq {first.get('seq')}: "
        f"recorded {first.get('recorded_v')!r}, re-run {first.get('rerun_v')!r}); "
        f"mode {result['mode'] or 'unknown'} ({run.path})"
    )
    return 1


if __name__ == "__main__":
    sys.exit(main())
