"""Data the fit cannot use is refused with one line naming the bag and the reason."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from elhs_core.params import from_mapping
from elhs_lab.identification.data import RefusedDataError, check, from_arrays
from elhs_lab.identification.synth import write_sim_bag

if TYPE_CHECKING:
    from conftest import Fitted


def _record(f: Fitted, **changes: np.ndarray) -> object:
    v = f.validation
    arrays = {"u_v": v.u_v, "x_m": v.x_m, "p1_pa": v.p1_pa, "p2_pa": v.p2_pa, **changes}
    return from_arrays("rec", v.dt_s, u_limit_v=10.0, **arrays)  # type: ignore[arg-type]


def test_good_data_passes(noisy: Fitted) -> None:
    check(_record(noisy))  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ("short", "too short"),
        ("no_p2", "p2_pa missing or invalid"),
        ("saturated", "at its limit"),
        ("quiet", "no excitation in the band"),
        ("still", "barely moved"),
    ],
)
def test_bad_data_is_refused(noisy: Fitted, change: str, words: str) -> None:
    v = noisy.validation
    n = v.n
    changes: dict[str, np.ndarray] = {}
    if change == "short":
        changes = {k: getattr(v, k)[:3000] for k in ("u_v", "x_m", "p1_pa", "p2_pa")}
    elif change == "no_p2":
        p2 = v.p2_pa.copy()
        p2[: n // 10] = np.nan
        changes = {"p2_pa": p2}
    elif change == "saturated":
        changes = {"u_v": np.where(np.arange(n) % 3 == 0, v.u_v, 10.0)}
    elif change == "quiet":
        changes = {"u_v": np.full(n, 0.05)}
    elif change == "still":
        changes = {"x_m": np.full(n, 0.01)}
    with pytest.raises(RefusedDataError) as info:
        check(_record(noisy, **changes))  # type: ignore[arg-type]
    assert words in str(info.value) and "\n" not in str(info.value)
    assert str(info.value).startswith("rec: ")


def _identify(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "elhs_lab.identification.fit", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_command_refuses_a_short_bag_and_a_non_bag(tmp_path: Path) -> None:
    params = from_mapping({"preset": "bench", "controller.name": "pid",
                           "trajectory.name": "excitation", "trajectory.amplitude_m": 0.018,
                           "trajectory.offset_m": 0.001, "loop.duration_s": 1.0})  # fmt: skip
    bag = write_sim_bag(tmp_path / "short", params)
    out = _identify(str(bag), "--out", str(tmp_path / "o"))
    assert out.returncode == 2
    assert out.stderr.strip() == f"error: {bag}: too short: 1.00 s of samples, at least 4 s"
    (tmp_path / "empty").mkdir()
    out = _identify(str(tmp_path / "empty"))
    assert out.returncode == 2 and out.stderr.startswith("error: ") and "not a bag" in out.stderr
    out = _identify(str(bag), "--fit", "flow_gain,colour")
    assert out.returncode == 2 and "--fit = 'colour': must be among flow_gain" in out.stderr
