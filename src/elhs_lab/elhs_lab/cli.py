"""Command line of the offline core: ``python -m elhs_lab.cli sim ...``.

``sim`` runs one closed loop offline and writes, under ``--out``:
``timeseries.npz`` (every channel of :data:`elhs_core.runner.CHANNELS`),
``metrics.json``, ``params.yaml`` (the full effective parameter set, loadable
with ``--params``) and ``plot.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from elhs_core.errors import ParameterError
from elhs_core.paramfile import (
    load_params_file,
    parse_set,
    render_config,
    render_nodes_config,
    render_reference,
)
from elhs_core.params import (
    CONTROLLER_NAMES,
    PRESETS,
    SuiteParams,
    default_controller,
    from_mapping,
    to_mapping,
)
from elhs_core.trajectories import TRAJECTORY_NAMES
from elhs_lab.comparison.experiments import TUNED_GAINS_FILE, choose_gain_set, gain_values

__all__ = ["main"]


def build_params(args: argparse.Namespace) -> SuiteParams:
    mapping: dict[str, Any] = {}
    if args.params is not None:
        mapping.update(load_params_file(Path(args.params)))
    if args.preset is not None:
        mapping["preset"] = args.preset
    controller = args.controller
    if controller is None and args.trajectory is not None:
        controller = default_controller(args.trajectory)
    for key, value in (
        ("controller.name", controller),
        ("trajectory.name", args.trajectory),
        ("loop.duration_s", args.duration),
    ):
        if value is not None:
            mapping[key] = value
    preset = str(mapping.get("preset", "bench"))
    gain_set = choose_gain_set(args.gains, preset, args.params is not None)
    if gain_set is not None:
        name = str(mapping.get("controller.name", from_mapping(mapping).controller.name))
        mapping.update(gain_values(name, gain_set, preset, TUNED_GAINS_FILE))
    mapping.update(parse_set(args.set))
    return from_mapping(mapping)


def _progress(fraction: float) -> None:
    if not sys.stdout.isatty():  # a log file gets a line per quarter, not a carriage-return bar
        if fraction == 0.0 or int(fraction * 20) % 5 == 0:
            print(f"  {fraction * 100:5.1f} %", flush=True)
        return
    bar = int(fraction * 30)
    print(f"\r  [{'#' * bar}{'.' * (30 - bar)}] {fraction * 100:5.1f} %", end="", flush=True)


def cmd_sim(args: argparse.Namespace) -> int:
    from elhs_core.runner import run_closed_loop
    from elhs_lab.analysis.plot import plot_run
    from elhs_lab.bags.storage import save_series

    params = build_params(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    gain_set = choose_gain_set(args.gains, params.preset, args.params is not None)
    gains = gain_set.value if gain_set is not None else f"of {args.params}"
    print(
        f"sim: controller={params.controller.name} trajectory={params.trajectory.name} "
        f"preset={params.preset} gains={gains} duration={params.loop.duration_s:g} s -> {out}/"
    )
    result = run_closed_loop(params, progress=None if args.quiet else _progress)
    if not args.quiet:
        _progress(1.0)
        if sys.stdout.isatty():
            print()
    metrics = result.metrics.as_dict_mm()
    summary = {
        "controller": params.controller.name,
        "trajectory": params.trajectory.name,
        "preset": params.preset,
        "gains": gains,
        "duration_s": params.loop.duration_s,
        "metrics": metrics,
        "wall_time_s": result.wall_time_s,
        "realtime_factor": result.realtime_factor,
    }
    (out / "metrics.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "params.yaml").write_text(yaml.safe_dump(to_mapping(params), sort_keys=False))
    save_series(out / "timeseries.npz", result.series)
    plot_run(result, out / "plot.png")
    width = max(len(k) for k in metrics)
    for key, value in metrics.items():
        shown = f"{value:.4f}" if isinstance(value, float) else str(value)
        print(f"  {key:<{width}}  {shown}")
    print(
        f"  realtime factor {result.realtime_factor:.1f}x; wrote metrics.json, timeseries.npz, "
        "params.yaml, plot.png"
    )
    return 0


def cmd_config(args: argparse.Namespace) -> int:
    if args.nodes:
        text = render_nodes_config()
    elif args.reference:
        text = render_reference()
    else:
        text = render_config(args.preset or "bench")
    if args.out:
        Path(args.out).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    from elhs_lab.comparison.parallel import engine
    from elhs_lab.comparison.tuning import TUNABLE, rig_entries, tune_all, write_tuning

    names = args.controllers.split(",") if args.controllers else list(TUNABLE)
    for name in names:
        if name not in TUNABLE:
            raise ParameterError("--controllers", name, "must be among " + ", ".join(TUNABLE))
    budget = 2 * args.budget  # the run at budget B is the first half of this one
    rig = None
    out, results_dir, docs = Path(args.out), Path(args.results), Path(args.docs)
    if args.params:
        rig = rig_entries(from_mapping(load_params_file(Path(args.params))))
        # an identified rig's gains go beside its file's results, not over the suite's
        stem = Path(args.params).stem
        out = Path(args.results) / f"tune_{stem}" / "tuned_gains.yaml"
        results_dir = docs = out.parent
        out.parent.mkdir(parents=True, exist_ok=True)
    with engine(args.workers) as eng:
        print(
            f"tune: {', '.join(names)}; Latin hypercube + Nelder-Mead, {budget} evaluations "
            f"each (convergence check at {args.budget}); {eng.description}"
            + (f"; rig of {args.params}" if args.params else "")
        )
        results = tune_all(names, budget, eng, progress=print, rig=rig)
    write_tuning(results, args.budget, out, results_dir, docs)
    for n, r in results.items():
        half = r.best_after(args.budget)
        print(
            f"  {n:<10} best {r.cost_mm:8.4f} mm after {r.evaluations} runs, "
            f"{half:8.4f} mm after {args.budget} ({(half - r.cost_mm) / r.cost_mm * 100:5.2f} %)"
        )
    print(f"tune: wrote {out}, {results_dir}/tuning.json, {docs}/figures/tuning.png")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from elhs_lab.comparison.compare import main_compare

    main_compare(Path(args.results), Path(args.docs), Path(args.gains), workers=args.workers)
    return 0


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="elhs_lab.cli", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("sim", help="one offline closed-loop run")
    sim.add_argument("--controller", choices=CONTROLLER_NAMES)
    sim.add_argument("--trajectory", choices=TRAJECTORY_NAMES)
    sim.add_argument("--duration", type=float, help="seconds of simulated time")
    sim.add_argument("--preset", choices=PRESETS)
    sim.add_argument("--params", help="YAML parameter file (plain or ros__parameters)")
    sim.add_argument(
        "--gains",
        help="tuned (config/tuned_gains.yaml) or paper (the preset's values); default: "
        "paper with --preset paper, else tuned; with --params: the file's",
    )
    sim.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one parameter, e.g. plant.friction=false (repeatable)",
    )
    sim.add_argument("--out", default="results/sim", help="output folder")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.set_defaults(func=cmd_sim)
    cfg = sub.add_parser("config", help="print a preset's complete ROS parameter file")
    cfg.add_argument("--preset", choices=PRESETS)
    cfg.add_argument("--nodes", action="store_true", help="config/nodes.yaml instead")
    cfg.add_argument("--reference", action="store_true", help="docs/parameters.md instead")
    cfg.add_argument("--out", help="write to this file instead of standard output")
    cfg.set_defaults(func=cmd_config)
    tun = sub.add_parser("tune", help="tune the compared controllers (same method and budget)")
    tun.add_argument("--controllers", help="comma-separated subset (default: all five)")
    tun.add_argument(
        "--budget",
        type=int,
        default=80,
        help="evaluations each B: the search runs 2B and reports the best at B and 2B",
    )
    tun.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local dask workers (default: one per core; 0: serial); SCHEDULER= for a cluster",
    )
    tun.add_argument(
        "--params",
        help="tune on the rig of this parameter file (e.g. identified.yaml); writes to "
        "RESULTS/tune_<file name>/",
    )
    tun.add_argument("--out", default="config/tuned_gains.yaml")
    tun.add_argument("--results", default="results")
    tun.add_argument("--docs", default="docs")
    tun.set_defaults(func=cmd_tune)
    cmp_ = sub.add_parser("compare", help="every controller on every experiment, both gain sets")
    cmp_.add_argument("--results", default="results")
    cmp_.add_argument("--docs", default="docs")
    cmp_.add_argument("--gains", default="config/tuned_gains.yaml")
    cmp_.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local dask workers (default: one per core; 0: serial); SCHEDULER= for a cluster",
    )
    cmp_.set_defaults(func=cmd_compare)
    sub.add_parser(
        "identify",
        help="fit the plant's parameters to bags (elhs-identify; identify --help for its options)",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["identify"]:  # its own parser: elhs_lab.identification.fit
        from elhs_lab.identification.fit import main as identify_main

        return identify_main(argv[1:])
    args = make_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except ParameterError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
