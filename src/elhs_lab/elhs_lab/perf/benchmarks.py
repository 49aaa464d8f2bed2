"""Benchmark of the offline core: ``python -m elhs_lab.perf.benchmarks --out results/bench.json``.

Measures, on this machine, with ``time.perf_counter_ns`` around each call:

* ``control_step_us_median`` / ``_p99``: one estimator update (differentiator +
  EDO, eq. 8/16/35) plus one step of ``gismc_ppc``, replayed on the sensor
  samples of a recorded bench-preset closed loop (every law in ``control_step_us``,
  the printed law also as ``control_step_us_median_paper_law``);
* ``plant_step_us_median`` / ``_p99``: 1 ms of simulated time of the ``bench``
  plant (10 RK4 sub-steps, every realism term on), and of the ``paper`` plant,
  replaying a recorded closed-loop command; ``plant_kernel_compiled`` says
  whether numba compiled the kernel (``ELHS_JIT=0`` measures plain CPython);
* ``offline_realtime_factor``: simulated seconds per wall second of the full
  closed loop (sensors, estimator, controller, plant, recording), 10 s of eq. 37;
* ``dask_speedup_2_vs_1``: the same batch of tuning runs
  (:func:`elhs_lab.comparison.tuning.run_cost`,
  16 gain sets of gismc_ppc x 8 runs of the tuning cost) on a local dask cluster of 2
  worker processes against 1 (cluster start-up excluded, after a warm-up batch, the
  faster of two timed batches),
  with ``tuning_runs_per_s_1_worker`` / ``_2_workers``;
* ``identify_60s_s``: :func:`elhs_lab.perf.identification.measure`, the time to identify
  the plant from a 60 s simulator bag with the bench noise (reading, checks, fit,
  parameter file and report; the bag is made first, not timed).

The JSON file is merged: keys written by other benchmarks are kept. ``--markdown
PATH`` also renders the merged file as Markdown (:mod:`elhs_lab.perf.page`; ``make
bench`` writes docs/benchmarks-results.md).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from elhs_core import plant_kernel
from elhs_core.assembly import make_controller, make_estimator, make_plant
from elhs_core.metrics import percentile
from elhs_core.params import CONTROLLER_NAMES, from_mapping
from elhs_core.runner import run_closed_loop
from elhs_lab.perf import page as benchreport
from elhs_lab.perf.identification import measure as bench_identify
from elhs_lab.revision import git_revision

__all__ = [
    "bench_control_step",
    "bench_dask_speedup",
    "bench_plant_step",
    "bench_realtime_factor",
    "main",
]


def _stats_us(ns: Sequence[int]) -> dict[str, float]:
    us = [v / 1000.0 for v in ns]
    return {
        "median": statistics.median(us),
        "p99": percentile(us, 99.0),
        "max": max(us),
        "samples": float(len(us)),
    }


def bench_control_step(controller: str, samples: int = 20000) -> dict[str, float]:
    """Estimator update + control step, replayed on recorded bench sensor data."""
    record = from_mapping(
        {"preset": "bench", "controller.name": "pid", "loop.duration_s": samples / 1000.0}
    )
    run = run_closed_loop(record)
    pos = run.series["position_m"].tolist()
    pl = (run.series["p1_pa"] - run.series["p2_pa"]).tolist()
    u_rec = run.series["command_v"].tolist()
    t = run.series["t_s"].tolist()
    params = from_mapping({"preset": "bench", "controller.name": controller})
    estimator = make_estimator(params)
    ctl = make_controller(params)
    clock = time.perf_counter_ns
    times: list[int] = []
    u_prev = 0.0
    for k in range(len(pos)):
        start = clock()
        est = estimator.update(pos[k], pl[k], u_prev)
        ctl.compute(t[k], pos[k], pl[k], est.diff_velocity_m_s, est.diff_acceleration_m_s2, est.edo)
        times.append(clock() - start)
        u_prev = u_rec[k]  # replay the recorded inputs: the timing sees realistic numbers
    return _stats_us(times[100:])


def bench_plant_step(preset: str, steps: int = 10000) -> dict[str, float]:
    """One plant step, replaying the command of a recorded closed loop (the rod moves
    as in service, away from the end stops where the flow terms are skipped)."""
    record = from_mapping({"preset": preset, "controller.name": "pid", "loop.duration_s": 10.0})
    commands = run_closed_loop(record).series["command_v"].tolist()
    plant = make_plant(from_mapping({"preset": preset}))
    clock = time.perf_counter_ns
    times: list[int] = []
    for k in range(steps):
        u = commands[k % len(commands)]
        start = clock()
        plant.step(u)
        times.append(clock() - start)
    return _stats_us(times)


def bench_realtime_factor(controller: str, preset: str, duration_s: float = 10.0) -> float:
    params = from_mapping(
        {"preset": preset, "controller.name": controller, "loop.duration_s": duration_s}
    )
    result = run_closed_loop(params)
    if result.metrics.diverged:
        raise RuntimeError(f"{controller} diverged on {preset}: no realtime factor from it")
    return result.realtime_factor


def bench_dask_speedup(gain_sets: int = 16) -> dict[str, float]:
    """Tuning runs per second on 1 and on 2 local dask workers, and the speed-up."""
    import numpy as np

    from elhs_lab.comparison import tuning
    from elhs_lab.comparison.parallel import engine

    rng = np.random.default_rng(0)
    names = tuning.TUNABLE["gismc_ppc"]
    sets = [
        {
            n: float(np.exp(rng.uniform(np.log(tuning.BOUNDS[n][0]), np.log(tuning.BOUNDS[n][1]))))
            for n in names
        }
        for _ in range(gain_sets)
    ]
    # random gain sets from the search space: some diverge early, as in the search
    jobs = [j for g in sets for j in tuning.tuning_jobs("gismc_ppc", g, tuning.TUNING_SEED, 0.25)]
    rate: dict[int, float] = {}
    reference: list[float] | None = None
    for workers in (1, 2):
        with engine(workers=workers) as eng:
            eng.map(tuning.run_cost, jobs[: 8 * workers])  # warm-up: imports, kernel cache
            best = float("inf")
            for _ in range(2):  # the faster of two batches: less of the machine's noise
                start = time.perf_counter()
                costs = eng.map(tuning.run_cost, jobs)
                best = min(best, time.perf_counter() - start)
            rate[workers] = len(jobs) / best
        if reference is None:
            reference = costs
        elif costs != reference:
            raise RuntimeError("dask: 2 workers gave other costs than 1")
    return {
        "tuning_runs_per_s_1_worker": rate[1],
        "tuning_runs_per_s_2_workers": rate[2],
        "dask_speedup_2_vs_1": rate[2] / rate[1],
        "tuning_runs_timed": float(len(jobs)),
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="elhs_lab.perf.benchmarks", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--out", default="results/bench.json")
    parser.add_argument("--markdown", type=Path, help="also write the results page here")
    args = parser.parse_args(argv)
    out = Path(args.out)
    results: dict[str, Any] = {}
    if out.exists():
        try:
            results = json.loads(out.read_text())
        except json.JSONDecodeError:
            results = {}
    print("bench: control step (estimator + law) per controller, 20000 replayed samples")
    per_law: dict[str, dict[str, float]] = {}
    for name in CONTROLLER_NAMES:
        per_law[name] = bench_control_step(name)
        s = per_law[name]
        print(f"  {name:<16} median {s['median']:6.2f} us   p99 {s['p99']:6.2f} us")
    headline = "gismc_ppc"
    print("bench: plant step, 1 ms of simulated time")
    plant = {p: bench_plant_step(p) for p in ("bench", "paper")}
    for p, s in plant.items():
        print(f"  {p:<16} median {s['median']:6.2f} us   p99 {s['p99']:6.2f} us")
    print("bench: full offline closed loop, 10 s of eq. 37 (pid: it completes on both plants)")
    rtf = {p: bench_realtime_factor("pid", p) for p in ("bench", "paper")}
    for p, v in rtf.items():
        print(f"  {p:<16} {v:6.1f}x real time")
    print("bench: tuning runs on a local dask cluster, 2 workers against 1")
    dask = bench_dask_speedup()
    print(
        f"  1 worker {dask['tuning_runs_per_s_1_worker']:6.2f} runs/s, 2 workers "
        f"{dask['tuning_runs_per_s_2_workers']:6.2f} runs/s: x{dask['dask_speedup_2_vs_1']:.2f}"
    )
    results.update(dask)
    print("bench: identification of a 60 s bag (elhs_lab.identification.fit, bench noise)")
    ident = bench_identify()
    print(f"  identify_60s_s {ident['identify_60s_s']:6.1f} s")
    results.update(ident)
    results.update(
        {
            "control_step_us_median": per_law[headline]["median"],
            "control_step_us_p99": per_law[headline]["p99"],
            "control_step_controller": headline,
            "control_step_us_median_paper_law": per_law["gismc_ppc_paper"]["median"],
            "control_step_us": per_law,
            "plant_step_us_median": plant["bench"]["median"],
            "plant_step_us_p99": plant["bench"]["p99"],
            "plant_step_us_median_paper": plant["paper"]["median"],
            "offline_realtime_factor": rtf["bench"],
            "offline_realtime_factor_paper": rtf["paper"],
            "offline_realtime_factor_run": "pid, sine (eq. 37), 10 s, bench preset",
            "plant_kernel_compiled": plant_kernel.JIT,
            "core_bench_context": {
                "python": sys.version.split()[0],
                "machine": platform.machine(),
                "processor_count": _cpu_count(),
                "git_revision": git_revision(),
                "utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            },
        }
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    print(f"bench: wrote {out}")
    if args.markdown is not None:
        benchreport.write(results, args.markdown)
        print(f"bench: wrote {args.markdown}")
    return 0


def _cpu_count() -> int:
    import os

    return os.cpu_count() or 0


if __name__ == "__main__":
    sys.exit(main())
