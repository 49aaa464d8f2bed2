"""Controller safety (saturation, NaN, invalid state) and a short closed loop of every law."""

from __future__ import annotations

import math

import pytest

from elhs_core.assembly import make_controller
from elhs_core.controllers.base import FLAG_FAULT, FLAG_SAFE_COMMAND, FLAG_SATURATED
from elhs_core.observer import EdoState
from elhs_core.params import CONTROLLER_NAMES, from_mapping
from elhs_core.runner import run_closed_loop

EDO = EdoState(0.0, 0.0, 0.0, 0.0, 0.0)
NAN = float("nan")


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
@pytest.mark.parametrize(
    "bad",
    [
        {"position_m": NAN},
        {"position_m": math.inf},
        {"load_pressure_pa": NAN},
        {"velocity_m_s": -math.inf},
        {"edo": EdoState(0.0, NAN, 0.0, 0.0, 0.0)},
    ],
)
def test_non_finite_input_gives_the_safe_command_and_a_fault(
    name: str, bad: dict[str, object]
) -> None:
    ctl = make_controller(from_mapping({"controller.name": name}))
    args: dict[str, object] = dict(
        position_m=0.001, load_pressure_pa=1e5, velocity_m_s=0.0, acceleration_m_s2=0.0, edo=EDO
    )
    args.update(bad)
    out = ctl.compute(0.1, **args)  # type: ignore[arg-type]
    assert out.command_v == 0.0
    assert out.flags & FLAG_FAULT and out.flags & FLAG_SAFE_COMMAND
    # and it recovers on the next good sample
    args.update(position_m=0.001, load_pressure_pa=1e5, velocity_m_s=0.0, edo=EDO)
    good = ctl.compute(0.101, **args)  # type: ignore[arg-type]
    assert math.isfinite(good.command_v) and not good.flags & FLAG_FAULT


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_command_is_saturated_and_flagged(name: str) -> None:
    # (no bumpless start: it would start the reference at the rod, 200 mm off)
    ctl = make_controller(
        from_mapping(
            {
                "controller.name": name,
                "controller.u_max_v": 2.0,
                "trajectory.start_tolerance_m": 1.0,
            }
        )
    )
    # a persistent 200 mm error (gismc_ppc's global surface starts at s = 0 and
    # p(t) hands the error over within a few hundred ms)
    outs = [
        ctl.compute(1.0 + k * 1e-3, -0.2, 0.0, -1.0, 0.0, EdoState(-0.2, -1.0, 0.0, 0.0, 0.0))
        for k in range(1000)
    ]
    assert all(abs(o.command_v) <= 2.0 for o in outs)
    saturated = [o for o in outs if o.flags & FLAG_SATURATED]
    assert saturated
    assert all(abs(o.command_unsaturated_v) > 2.0 for o in saturated)


def test_stale_state_reported_by_the_caller_forces_the_safe_command() -> None:
    ctl = make_controller(from_mapping({"controller.name": "pid"}))
    out = ctl.compute(0.2, 0.0, 0.0, 0.0, 0.0, EDO, state_flags=8)
    assert out.command_v == 0.0 and out.flags & 8 and out.flags & FLAG_FAULT


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
@pytest.mark.parametrize("preset", ["paper", "bench"])
def test_short_closed_loop_of_every_controller(name: str, preset: str) -> None:
    params = from_mapping(
        {
            "preset": preset,
            "controller.name": name,
            "trajectory.name": "sine",
            "loop.duration_s": 1.0,
        }
    )
    result = run_closed_loop(params)
    s = result.series
    assert len(s["t_s"]) >= 1
    assert all(math.isfinite(u) and abs(u) <= 10.0 for u in s["command_v"])
    m = result.metrics
    if name == "pid" or (name == "pidff" and preset == "paper"):
        # the PID family is stable over this second (no end stops on eq. 1)
        assert not m.diverged
        assert m.max_abs_error_m < 0.02
    elif name == "pidff":
        # Table 2's Kv = 60 is 19 times the flow feed-forward: the rod overshoots
        # into the end stop of the bench plant (docs/paper-errata.md, item 3)
        assert m.diverged
    elif name == "gismc_ppc":
        assert not m.diverged and m.max_abs_error_m < 1e-3
    else:
        # the laws that cancel h through a 1 ms hold diverge within 0.4 s at 1 kHz
        # with the differentiator and the EDO, on either plant (docs/paper-errata.md,
        # item 5); the run stops there and says so
        assert name in ("asmc", "bceso", "gismc_ppc_paper")
        assert m.diverged
        assert len(s["t_s"]) < 0.4 * params.loop.rate_hz
