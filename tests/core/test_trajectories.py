"""Reference trajectories: derivatives, printed equations, jumps, parameter checks."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from elhs_core.errors import ParameterError
from elhs_core.trajectories import (
    TRAJECTORY_NAMES,
    ChirpTrajectory,
    ConstantTrajectory,
    Eq38Trajectory,
    ExcitationTrajectory,
    PulseTrajectory,
    SineTrajectory,
    SquareTrajectory,
    Trajectory,
    TrajectoryParams,
    make_trajectory,
)

H = 1e-6  # central-difference step, s

CASES = {
    "square_ideal": TrajectoryParams("square"),
    "square_smooth": TrajectoryParams("square", transition_s=0.3),
    "square_smooth_duty": TrajectoryParams("square", duty=0.25, period_s=2.0, transition_s=0.5),
    "sine": TrajectoryParams("sine"),
    "sine_offset": TrajectoryParams("sine", offset_m=0.003, frequency_hz=1.0),
    "eq38": TrajectoryParams("eq38"),
    "chirp": TrajectoryParams("chirp"),
    "chirp_fast": TrajectoryParams("chirp", chirp_f0_hz=0.2, chirp_f1_hz=2.0, chirp_duration_s=3.0),
    "pulse_ideal": TrajectoryParams("pulse"),
    "pulse_smooth": TrajectoryParams("pulse", transition_s=0.4),
    "constant": TrajectoryParams("constant", value_m=0.007),
}


def _kinks(traj: Trajectory, t_end: float) -> list[float]:
    """Instants where some derivative is allowed to jump."""
    points = [0.0, *traj.jump_times(t_end)]
    tau = traj.params.transition_s
    if tau > 0.0:
        points += [x + tau for x in traj.jump_times(t_end)]
    if isinstance(traj, ChirpTrajectory):
        points.append(traj.params.chirp_duration_s)
    return points


def _sample_points(traj: Trajectory, t_end: float = 14.0) -> list[float]:
    grid = np.arange(0.0031, t_end, 0.0173)
    # dense points inside every smooth transition
    tau = traj.params.transition_s
    for jump in traj.jump_times(t_end):
        if tau > 0.0:
            grid = np.append(grid, jump + tau * np.linspace(0.01, 0.99, 41))
    kinks = _kinks(traj, t_end)
    return [float(x) for x in grid if min(abs(x - k) for k in kinks) > 10 * H]


@pytest.mark.parametrize("case", sorted(CASES))
def test_each_derivative_matches_central_difference_of_the_level_below(case: str) -> None:
    traj = make_trajectory(CASES[case])
    points = _sample_points(traj)
    values = np.array([traj.sample(t) for t in points])
    plus = np.array([traj.sample(t + H) for t in points])
    minus = np.array([traj.sample(t - H) for t in points])
    for level in range(3):
        numeric = (plus[:, level] - minus[:, level]) / (2.0 * H)
        analytic = values[:, level + 1]
        scale = max(1e-3, float(np.max(np.abs(analytic))))
        np.testing.assert_allclose(
            analytic, numeric, rtol=1e-6, atol=1e-6 * scale, err_msg=f"{case} level {level}"
        )


@pytest.mark.parametrize("case", ["square_smooth", "square_smooth_duty", "pulse_smooth"])
def test_smooth_transitions_are_continuous_up_to_the_jerk(case: str) -> None:
    traj = make_trajectory(CASES[case])
    tau = traj.params.transition_s
    for jump in traj.jump_times(12.0):
        for edge in (jump, jump + tau):
            # the snap (4th derivative) jumps, so the jerk moves ~2e3 m/s^3 per second here
            before = traj.sample(edge - 1e-11)
            after = traj.sample(edge + 1e-11)
            np.testing.assert_allclose(after, before, atol=1e-6)


def test_smooth_transition_shape() -> None:
    amp, tau = 0.02, 0.3
    traj = make_trajectory(TrajectoryParams("square", transition_s=tau))
    rise = traj.jump_times(4.0)[0]
    assert rise == 2.0
    assert traj.sample(rise) == (0.0, 0.0, 0.0, 0.0)
    assert traj.sample(rise + tau) == pytest.approx((amp, 0.0, 0.0, 0.0), abs=1e-9)
    mid = traj.sample(rise + tau / 2)
    assert mid[0] == pytest.approx(amp / 2)
    assert mid[1] == pytest.approx(2.1875 * amp / tau)  # 140 / 64
    assert mid[2] == pytest.approx(0.0, abs=1e-12)
    fall = traj.sample(4.0 + tau / 2)
    assert fall[0] == pytest.approx(amp / 2)
    assert fall[1] == pytest.approx(-2.1875 * amp / tau)


def test_eq37_as_printed_in_mm() -> None:
    traj = make_trajectory(TrajectoryParams("sine"))
    for t in np.linspace(0.0, 12.0, 97):
        printed_mm = 10.0 + 10.0 * math.sin(0.5 * math.pi * t - math.pi / 2)
        assert traj.sample(float(t))[0] * 1e3 == pytest.approx(printed_mm, abs=1e-12)
    assert traj.sample(1.0)[0] * 1e3 == pytest.approx(10.0)
    assert traj.sample(2.0)[0] * 1e3 == pytest.approx(20.0)
    assert traj.sample(4.0)[0] * 1e3 == pytest.approx(0.0, abs=1e-12)
    # peak velocity of eq. 37: 10 mm * 0.5 pi rad/s at t = 1 s
    assert traj.sample(1.0)[1] * 1e3 == pytest.approx(5.0 * math.pi)


def test_eq38_as_printed_in_mm() -> None:
    traj = make_trajectory(TrajectoryParams("eq38"))
    for t in np.linspace(0.0, 12.0, 97):
        printed_mm = 10.0 * (1.0 - math.cos(math.pi * t)) * (1.0 - math.exp(-t))
        assert traj.sample(float(t))[0] * 1e3 == pytest.approx(printed_mm, abs=1e-12)
    assert traj.sample(1.0)[0] * 1e3 == pytest.approx(20.0 * (1.0 - math.exp(-1.0)))
    assert traj.sample(3.0)[0] * 1e3 == pytest.approx(20.0 * (1.0 - math.exp(-3.0)))
    assert traj.sample(2.0)[0] == pytest.approx(0.0, abs=1e-15)


def test_chirp_instantaneous_frequency_sweeps_f0_to_f1() -> None:
    params = TrajectoryParams("chirp")
    traj = make_trajectory(params)
    assert isinstance(traj, ChirpTrajectory)
    assert traj.instantaneous_frequency_hz(0.0) == 0.5
    assert traj.instantaneous_frequency_hz(5.0) == pytest.approx(0.75)
    assert traj.instantaneous_frequency_hz(10.0) == 1.0
    assert traj.instantaneous_frequency_hz(30.0) == 1.0
    # Peaks (r = A) lie 2 pi of phase apart, so for a linear sweep the inverse of each
    # peak-to-peak interval is the frequency at the interval's midpoint.
    t = np.arange(0.0, 16.0, 1e-4)
    velocity = np.array([traj.sample(float(x))[1] for x in t])
    down = np.flatnonzero((velocity[:-1] > 0.0) & (velocity[1:] <= 0.0))
    peaks = t[down] + 1e-4 * velocity[down] / (velocity[down] - velocity[down + 1])
    assert peaks.size >= 10
    for a, b in itertools.pairwise(peaks):
        mid = 0.5 * (a + b)
        if a < 10.0 < b:
            continue  # interval straddles the end of the sweep
        expected = 0.5 + 0.05 * mid if b <= 10.0 else 1.0
        assert 1.0 / (b - a) == pytest.approx(expected, rel=1e-5)
    assert 1.0 / (peaks[1] - peaks[0]) < 0.6
    assert 1.0 / (peaks[-1] - peaks[-2]) == pytest.approx(1.0, rel=1e-5)
    values = np.array([traj.sample(float(x))[0] for x in t])
    assert values.min() == pytest.approx(0.0, abs=1e-9)
    assert values.max() == pytest.approx(0.020, abs=1e-9)
    assert traj.sample(0.0) == (0.0, 0.0, 0.0, 0.0)


def test_square_levels_and_jump_times() -> None:
    traj = make_trajectory(TrajectoryParams("square"))
    assert traj.jump_times(10.0) == [2.0, 4.0, 6.0, 8.0, 10.0]
    assert traj.jump_times(1.9) == []
    assert traj.sample(0.0)[0] == 0.0
    assert traj.sample(1.999)[0] == 0.0
    assert traj.sample(2.0)[0] == 0.020  # value from the right at a jump
    assert traj.sample(3.999)[0] == 0.020
    assert traj.sample(4.0)[0] == 0.0
    assert traj.sample(6.5) == (0.020, 0.0, 0.0, 0.0)

    quarter = make_trajectory(TrajectoryParams("square", duty=0.25, offset_m=0.001))
    jumps = quarter.jump_times(8.5)
    assert jumps == [3.0, 4.0, 7.0, 8.0]
    for jump, rising in zip(jumps, [True, False, True, False], strict=True):
        before = quarter.sample(jump - 1e-9)[0]
        after = quarter.sample(jump + 1e-9)[0]
        assert after - before == pytest.approx(0.020 if rising else -0.020)
    assert quarter.sample(0.5)[0] == 0.001


def test_pulse_levels_and_jump_times() -> None:
    traj = make_trajectory(TrajectoryParams("pulse"))
    assert traj.jump_times(10.0) == [1.0, 5.0]
    assert traj.jump_times(3.0) == [1.0]
    assert traj.jump_times(0.5) == []
    assert traj.sample(0.999)[0] == 0.0
    assert traj.sample(1.0)[0] == 0.020
    assert traj.sample(4.999)[0] == 0.020
    assert traj.sample(5.0)[0] == 0.0
    assert traj.sample(50.0)[0] == 0.0


@pytest.mark.parametrize("name", ["sine", "eq38", "chirp", "constant"])
def test_smooth_shapes_have_no_jumps(name: str) -> None:
    assert make_trajectory(TrajectoryParams(name)).jump_times(100.0) == []


def test_constant_and_rest_before_start() -> None:
    assert make_trajectory(TrajectoryParams("constant", value_m=0.004)).sample(3.0) == (
        0.004,
        0.0,
        0.0,
        0.0,
    )
    for name in TRAJECTORY_NAMES:
        traj = make_trajectory(TrajectoryParams(name, offset_m=0.002))
        start = traj.sample(0.0)
        assert traj.sample(-1.0) == (start[0], 0.0, 0.0, 0.0)


@pytest.mark.parametrize("bad_t", [math.nan, math.inf, -math.inf])
def test_non_finite_time_is_refused(bad_t: float) -> None:
    for name in TRAJECTORY_NAMES:
        with pytest.raises(ValueError, match="finite"):
            make_trajectory(TrajectoryParams(name)).sample(bad_t)


def test_factory_classes() -> None:
    expected = {
        "square": SquareTrajectory,
        "sine": SineTrajectory,
        "eq38": Eq38Trajectory,
        "chirp": ChirpTrajectory,
        "pulse": PulseTrajectory,
        "constant": ConstantTrajectory,
        "excitation": ExcitationTrajectory,
    }
    assert set(TRAJECTORY_NAMES) == set(expected)
    for name, cls in expected.items():
        assert type(make_trajectory(TrajectoryParams(name))) is cls


BAD = [
    ("name", {"name": "triangle"}),
    ("name", {"name": 3}),
    ("amplitude_m", {"amplitude_m": math.nan}),
    ("amplitude_m", {"amplitude_m": "20 mm"}),
    ("offset_m", {"offset_m": math.inf}),
    ("period_s", {"period_s": 0.0}),
    ("period_s", {"period_s": -4.0}),
    ("period_s", {"period_s": True}),
    ("duty", {"duty": 0.0}),
    ("duty", {"duty": 1.0}),
    ("duty", {"duty": 1.5}),
    ("duty", {"duty": math.nan}),
    ("transition_s", {"transition_s": -0.1}),
    ("transition_s", {"transition_s": 2.01}),
    ("transition_s", {"transition_s": 0.9, "duty": 0.2}),
    ("transition_s", {"name": "pulse", "transition_s": 4.5}),
    ("frequency_hz", {"frequency_hz": 0.0}),
    ("eq38_frequency_hz", {"eq38_frequency_hz": -0.5}),
    ("chirp_f0_hz", {"chirp_f0_hz": 0.0}),
    ("chirp_f1_hz", {"chirp_f1_hz": 0.4}),
    ("chirp_f1_hz", {"chirp_f1_hz": math.inf}),
    ("chirp_duration_s", {"chirp_duration_s": 0.0}),
    ("pulse_start_s", {"pulse_start_s": -1.0}),
    ("pulse_width_s", {"pulse_width_s": 0.0}),
    ("value_m", {"value_m": math.nan}),
]


@pytest.mark.parametrize(("field", "overrides"), BAD)
def test_bad_parameter_is_refused_naming_the_field(
    field: str, overrides: dict[str, object]
) -> None:
    kwargs: dict[str, object] = {"name": "square", **overrides}
    with pytest.raises(ParameterError) as info:
        TrajectoryParams(**kwargs)  # type: ignore[arg-type]
    assert info.value.name == f"trajectory.{field}"
    message = str(info.value)
    assert message.startswith(f"trajectory.{field} = ")
    assert "\n" not in message


def test_unknown_name_lists_allowed_names() -> None:
    with pytest.raises(ParameterError) as info:
        TrajectoryParams("triangle")
    for name in TRAJECTORY_NAMES:
        assert name in str(info.value)


def test_transition_limits_apply_to_their_own_shape_only() -> None:
    TrajectoryParams("sine", transition_s=10.0)
    TrajectoryParams("pulse", transition_s=3.0)  # > half of the square period, < width
    TrajectoryParams("square", transition_s=2.0)  # equal to the high and low times
