"""Time series on disk: one NPZ file, one array per channel, SI units."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

__all__ = ["load_series", "save_series"]


def save_series(path: Path, series: dict[str, npt.NDArray[np.float64]]) -> None:
    np.savez_compressed(path, **series)  # type: ignore[arg-type]


def load_series(path: Path) -> dict[str, npt.NDArray[np.float64]]:
    with np.load(path) as data:
        return {name: np.asarray(data[name], dtype=np.float64) for name in data.files}
