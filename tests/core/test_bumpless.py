"""Bumpless start (docs/bridge.md): the reference starts at the measured position and
joins the trajectory within the bounds of trajectory.start_*; offline, in the core the
simulator's nodes and the rig's controller use alike."""

from __future__ import annotations

import dataclasses

import numpy as np

from elhs_core.params import preset
from elhs_core.runner import run_closed_loop
from elhs_core.trajectories import BumplessStart, TrajectoryParams, make_trajectory


def test_the_reference_starts_at_the_rod_and_joins_within_its_bounds() -> None:
    p = TrajectoryParams(name="sine")
    ref = BumplessStart(make_trajectory(p), p)
    ref.anchor(0.0, 0.010)  # 10 mm away from the sine's start (0 mm)
    assert ref.sample(0.0)[0] == 0.010 and ref.sample(0.0)[1] == 0.0
    t = np.arange(0.0, ref.duration_s + 0.5, 1e-3)
    offset = np.array([ref.sample(ti)[0] - make_trajectory(p).sample(ti)[0] for ti in t])
    speed = np.gradient(offset, t)
    accel = np.gradient(speed, t)
    assert np.max(np.abs(speed)) <= p.start_speed_max_m_s * 1.001
    assert np.max(np.abs(accel)) <= p.start_acceleration_max_m_s2 * 1.01
    assert offset[-1] == 0.0 and ref.duration_s < 1.5
    print(f"10 mm joined in {ref.duration_s:.3f} s")


def test_within_the_sensor_noise_the_trajectory_is_as_is() -> None:
    p = TrajectoryParams(name="square")
    ref = BumplessStart(make_trajectory(p), p)
    ref.anchor(0.0, 2e-6)
    assert ref.duration_s == 0.0
    assert ref.sample(0.3) == make_trajectory(p).sample(0.3)


def test_a_run_10_mm_off_the_start_has_its_error_set_by_the_transition() -> None:
    base = preset("bench")
    start = dataclasses.replace(base.plant, initial_position_m=0.010)
    params = dataclasses.replace(base, plant=start)
    with_start = run_closed_loop(params)
    stepped = dataclasses.replace(
        params, trajectory=dataclasses.replace(params.trajectory, start_tolerance_m=1.0)
    )
    without = run_closed_loop(stepped)  # a tolerance of 1 m: the old step of 10 mm
    e_with = float(np.max(np.abs(with_start.series["error_m"])))
    e_without = float(np.max(np.abs(without.series["error_m"])))
    print(f"max |e|: {e_with * 1e3:.3f} mm bumpless, {e_without * 1e3:.3f} mm with the step")
    assert e_without > 0.009  # the step: the whole 10 mm at t = 0
    assert e_with < 0.1 * e_without
    assert not with_start.metrics.diverged
