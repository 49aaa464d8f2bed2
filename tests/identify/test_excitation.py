"""The excitation trajectory: its lines, range, derivatives, start and limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from elhs_core.errors import ParameterError
from elhs_core.params import from_mapping
from elhs_core.trajectories import (
    ExcitationTrajectory,
    TrajectoryParams,
    excitation_design,
    make_trajectory,
)

P = TrajectoryParams("excitation", amplitude_m=0.018, offset_m=0.001)


def test_lines_band_and_crest_factor() -> None:
    traj = make_trajectory(P)
    assert isinstance(traj, ExcitationTrajectory)
    f = traj.frequencies_hz
    assert f[0] == pytest.approx(0.1) and f[-1] == pytest.approx(80.0)
    assert np.all(np.diff(f) > 0) and 40 <= f.size <= 60
    ks, _, top, bottom = excitation_design(0.1, 80.0, 60)
    crest = max(top, -bottom) / math.sqrt(len(ks) / 2)
    assert crest < 3.0  # Schroeder's phases alone give 4.5 on these lines


def test_spectrum_has_only_the_lines() -> None:
    traj = make_trajectory(P)
    dt = 1e-3
    t = np.arange(10.0, 20.0, dt)  # one whole period after the fade-in
    r = np.array([traj.sample(x)[0] for x in t])
    spec = np.abs(np.fft.rfft(r - r.mean())) / t.size
    freqs = np.fft.rfftfreq(t.size, dt)
    on = np.isin(np.round(freqs, 6), np.round(traj.frequencies_hz, 6))
    assert on.sum() == traj.frequencies_hz.size
    assert spec[~on].max() < 1e-6 * spec[on].min()
    assert np.allclose(spec[on], spec[on][0], rtol=1e-6)  # equal amplitudes


def test_range_start_and_derivatives() -> None:
    traj = make_trajectory(P)
    assert traj.sample(0.0) == (0.001, 0.0, 0.0, 0.0) == traj.sample(-1.0)
    r = np.array([traj.sample(x)[0] for x in np.arange(0.0, 20.0, 2e-4)])
    assert r.min() >= 0.001 - 0.002 * 0.018 and r.max() <= 0.019 + 0.002 * 0.018
    assert r.max() - r.min() > 0.99 * 0.018
    h = 1e-6
    for t in (0.013, 0.5, 0.999, 1.7, 13.31):  # in the fade-in and after it
        lo, mid, hi = traj.sample(t - h), traj.sample(t), traj.sample(t + h)
        for i in range(3):
            d = (hi[i] - lo[i]) / (2 * h)
            assert d == pytest.approx(mid[i + 1], rel=1e-4, abs=1e-6 * (1 + abs(mid[i + 1])))


@pytest.mark.parametrize(
    ("mapping", "field"),
    [
        ({"trajectory.amplitude_m": 0.03}, "trajectory.amplitude_m"),
        ({"trajectory.offset_m": -0.005}, "trajectory.amplitude_m"),
        ({"trajectory.excitation_f_max_hz": 300.0}, "trajectory.excitation_f_max_hz"),
        ({"trajectory.excitation_f_max_hz": 0.05}, "trajectory.excitation_f_max_hz"),
        ({"trajectory.excitation_lines": 0}, "trajectory.excitation_lines"),
    ],
)
def test_limits_are_refused_naming_the_field(mapping: dict[str, object], field: str) -> None:
    with pytest.raises(ParameterError) as info:
        from_mapping({"trajectory.name": "excitation", "trajectory.amplitude_m": 0.018,
                      "trajectory.offset_m": 0.001, **mapping})  # fmt: skip
    assert info.value.name == field and "\n" not in str(info.value)
