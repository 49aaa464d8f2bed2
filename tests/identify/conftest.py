"""Bags of the identification tests: 20 s excitation runs of the offline simulator on the
changed plant (hidden from the fit), with and without the bench noise, made and fitted
once per session (about 20 s in all)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

from elhs_core.params import preset
from elhs_lab.identification.data import IdData, check, load_bag
from elhs_lab.identification.fit import Identification, identify
from elhs_lab.identification.synth import CHANGED_PLANT, excitation_params, write_sim_bag

DURATION_S = 20.0


@dataclass
class Fitted:
    bag: Path
    ident: Identification
    validation: IdData


def _fit(bag: Path) -> Fitted:
    data, _ = load_bag(bag)
    check(data)
    cut = round(0.75 * data.n)
    est, val = data.part(0, cut, "first 3/4"), data.part(cut, data.n, "last 1/4")
    return Fitted(bag, identify([est], [val], preset("bench")), val)


@pytest.fixture(scope="session")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("identify_bags")
    return {
        label: write_sim_bag(root / label, excitation_params(DURATION_S, CHANGED_PLANT, noise))
        for label, noise in (("noiseless", False), ("noise", True))
    }


@pytest.fixture(scope="session")
def noiseless(bags: dict[str, Path]) -> Fitted:
    return _fit(bags["noiseless"])


@pytest.fixture(scope="session")
def noisy(bags: dict[str, Path]) -> Fitted:
    return _fit(bags["noise"])
