"""The result of an identification (:mod:`elhs_lab.identification.fit`): the estimates, their
uncertainty and the fit percentages, as the report (:mod:`elhs_lab.identification.report`)
and ``identify.json`` read them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from elhs_core.params import SuiteParams
from elhs_lab.identification.model import PARAMETERS

__all__ = ["CHANNELS", "Z95", "Identification"]

F64 = npt.NDArray[np.float64]
CHANNELS = ("position_m", "p1_pa", "p2_pa")
"""The measured channels the fit compares, in this order in every fit list."""
Z95 = 1.959964
"""Half-width of a 95 % interval in standard errors."""


@dataclass
class Identification:
    """The result of a fit: estimates, their uncertainty, the fit percentages."""

    keys: list[str]
    prior: F64
    theta: F64
    se: F64
    corr: F64
    lower: F64
    upper: F64
    base: SuiteParams
    params: SuiteParams  # the parameter file written: base with the estimates
    horizon_s: float
    fit_estimation: list[float]
    fit_validation: list[float]
    fit_validation_free_run: list[float]
    sources: list[str]
    validation_sources: list[str]
    samples: int
    function_evaluations: int
    wall_time_s: float
    start: F64  # where the simulation-error fit started (equation-error friction)
    status: str
    series: dict[str, dict[str, F64]] = field(default_factory=dict)  # for the report

    def estimates(self) -> list[dict[str, Any]]:
        out = []
        for i, key in enumerate(self.keys):
            p = PARAMETERS[key]
            v, se = float(self.theta[i]), float(self.se[i])
            out.append(
                {
                    "key": key,
                    "parameter": p.name,
                    "unit": p.unit,
                    "prior": float(self.prior[i]),
                    "estimate": v,
                    "standard_error": se,
                    "ci95": [v - Z95 * se, v + Z95 * se],
                    "relative_se_pct": 100.0 * se / abs(v) if v else math.inf,
                    "change_from_prior_pct": (
                        100.0 * (v / self.prior[i] - 1.0) if self.prior[i] else math.nan
                    ),
                    "at_bound": bool(
                        np.isclose(v, self.lower[i], rtol=1e-6, atol=1e-15)
                        or np.isclose(v, self.upper[i], rtol=1e-6, atol=1e-15)
                    ),
                }
            )
        return out

    def as_dict(self) -> dict[str, Any]:
        return {
            "sources": self.sources,
            "validation_sources": self.validation_sources,
            "samples": self.samples,
            "horizon_s": self.horizon_s,
            "channels": list(CHANNELS),
            "fit_pct": {
                "estimation": dict(zip(CHANNELS, self.fit_estimation, strict=True)),
                "validation": dict(zip(CHANNELS, self.fit_validation, strict=True)),
                "validation_free_run": dict(
                    zip(CHANNELS, self.fit_validation_free_run, strict=True)
                ),
            },
            "estimates": self.estimates(),
            "correlations": {
                "keys": self.keys,
                "matrix": [[float(c) for c in row] for row in self.corr],
            },
            "equation_error_start": dict(zip(self.keys, self.start.tolist(), strict=True)),
            "function_evaluations": self.function_evaluations,
            "wall_time_s": self.wall_time_s,
            "optimizer_status": self.status,
        }
