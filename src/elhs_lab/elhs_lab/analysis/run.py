"""A recorded (or simulated) run as the analysis sees it: its own module, so that the
analysis, its figures, its report and the re-runs share the type without importing
each other."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from elhs_core.params import SuiteParams
from elhs_lab.bags.table import BagContents, Topic

__all__ = ["Run"]

F64 = npt.NDArray[np.float64]


@dataclass
class Run:
    """One recorded (or simulated) run: aligned series on the sample grid and results."""

    path: Path
    label: str
    meta: dict[str, str]
    params: SuiteParams
    tree: dict[str, Any]
    series: dict[str, F64]
    streams: dict[str, Topic] = field(default_factory=dict)
    contents: BagContents | None = None
    simulated: bool = False
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    results: dict[str, Any] = field(default_factory=dict)

    @property
    def trajectory(self) -> str:
        return self.meta.get("trajectory") or self.params.trajectory.name

    @property
    def controller(self) -> str:
        return self.meta.get("controller") or self.params.controller.name

    @property
    def mode(self) -> str:
        return self.meta.get("mode", "")
