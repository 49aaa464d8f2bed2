"""The tuner of docs/comparison.md: same method for all, budget-prefix property,
and dask results identical to the serial run."""

from __future__ import annotations

import pytest

from elhs_lab.comparison.parallel import Engine, engine
from elhs_lab.comparison.tuning import BOUNDS, CONFIGURATION, TUNABLE, tune

SCALE = 0.02  # runs of 0.1-0.12 s: machinery, not a tuning


def test_every_tuned_gain_has_documented_bounds_and_the_same_policy() -> None:
    for names in TUNABLE.values():
        for name in names:
            lo, hi = BOUNDS[name]
            assert 0 < lo < hi and hi / lo >= 999.0, name  # about three decades each
    assert CONFIGURATION["bceso"]["observer.h_source"] == "observer"


def test_a_run_at_budget_b_is_the_first_half_of_the_run_at_2b() -> None:
    short = tune("pid", 10, SCALE, engine=Engine(), global_per_dim=2)
    long = tune("pid", 20, SCALE, engine=Engine(), global_per_dim=2)
    assert short.evaluations == 10 and long.evaluations == 20
    assert long.history[:10] == short.history
    assert long.best_after(10) == short.cost_mm
    assert long.cost_mm <= short.cost_mm
    # the search did not start from the published gains
    assert all(BOUNDS[k][0] <= v <= BOUNDS[k][1] for k, v in long.gains.items())


def test_dask_gives_the_serial_results_for_the_same_seed() -> None:
    serial = tune("pidff", 12, SCALE, engine=Engine(), global_per_dim=2)
    with engine(workers=2) as eng:
        assert eng.workers == 2
        parallel = tune("pidff", 12, SCALE, engine=eng, global_per_dim=2)
    assert parallel.history == serial.history
    assert parallel.gains == serial.gains
    other_seed = tune("pidff", 12, SCALE, engine=Engine(), seed=3, global_per_dim=2)
    assert other_seed.history != serial.history


@pytest.mark.parametrize("workers", [0])
def test_serial_engine_maps_in_order(workers: int) -> None:
    with engine(workers=workers) as eng:
        assert eng.client is None
        assert eng.map(abs, [-3, 2, -1]) == [3, 2, 1]


def test_the_published_tuning_converged_and_says_how() -> None:
    """config/tuned_gains.yaml (make tune; results/tuning.json has the same report and the
    histories): every controller's best cost at twice the budget is within 2 % of its
    best at the budget, with the keys docs/comparison.md describes."""
    from pathlib import Path

    import yaml

    path = Path(__file__).resolve().parents[2] / "config" / "tuned_gains.yaml"
    data = yaml.safe_load(path.read_text())
    assert set(data["report"]) == set(TUNABLE)
    for name, r in data["report"].items():
        for key in ("best_cost", "evaluations", "best_cost_at_half_budget", "seed"):
            assert key in r, (name, key)
        assert r["evaluations"] == data["budget"]
        assert r["best_cost"] <= r["best_cost_at_half_budget"] <= 1.02 * r["best_cost"], name
