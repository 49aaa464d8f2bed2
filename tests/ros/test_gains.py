"""Which gains a run uses: the tuned ones of config/tuned_gains.yaml by default on the
bench preset, the preset's (Table 2) on the paper preset or with ``--gains paper``, a
parameter file's own with ``--params``; the same rule for ``make run``, ``make sim``
and ``rerun``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from elhs_bringup.run import build_params, make_parser
from elhs_core.errors import ParameterError
from elhs_core.params import flatten, from_mapping, to_mapping
from elhs_lab.comparison.experiments import (
    TUNED_GAINS_FILE,
    GainSet,
    choose_gain_set,
    gain_values,
    load_tuned_gains,
)

ROOT = Path(__file__).resolve().parents[2]
TUNED = load_tuned_gains(ROOT / TUNED_GAINS_FILE)


def _flat(params: object) -> dict[str, object]:
    return flatten(to_mapping(params))


def test_the_tuned_file_covers_the_five_tuned_controllers() -> None:
    assert set(TUNED) == {"pid", "pidff", "asmc", "bceso", "gismc_ppc"}


@pytest.mark.parametrize("controller", sorted(TUNED))
def test_paper_undoes_every_tuned_entry(controller: str) -> None:
    tuned = gain_values(controller, GainSet.TUNED, "bench", ROOT / TUNED_GAINS_FILE)
    paper = gain_values(controller, GainSet.PAPER, "bench", ROOT / TUNED_GAINS_FILE)
    assert tuned == TUNED[controller] and set(paper) == set(tuned)
    preset = _flat(from_mapping({"preset": "bench", "controller.name": controller}))
    assert all(paper[k] == preset[k] for k in paper)
    assert any(paper[k] != tuned[k] for k in paper)


def test_default_set_and_refusal() -> None:
    assert choose_gain_set(None, "bench", from_file=False) is GainSet.TUNED
    assert choose_gain_set(None, "paper", from_file=False) is GainSet.PAPER
    assert choose_gain_set(None, "bench", from_file=True) is None
    assert choose_gain_set("paper", "bench", from_file=True) is GainSet.PAPER
    with pytest.raises(ParameterError, match=r"^--gains = 'best': one of tuned, paper$"):
        choose_gain_set("best", "bench", from_file=False)
    # a controller the tuning did not cover keeps the preset's values
    assert gain_values("gismc_ppc_paper", GainSet.TUNED, "bench", ROOT / TUNED_GAINS_FILE) == {}


def _run_params(*argv: str) -> dict[str, object]:
    return _flat(build_params(make_parser().parse_args(list(argv))))


def test_make_run_takes_the_tuned_gains_by_default_and_paper_on_request(tmp_path: Path) -> None:
    default = _run_params("--controller", "pidff")
    assert all(default[k] == v for k, v in TUNED["pidff"].items())
    paper = _run_params("--controller", "pidff", "--gains", "paper")
    assert paper["controller.pidff.kp"] == 50.0 and paper["controller.pidff.ki"] == 10.0
    on_paper_preset = _run_params("--controller", "pidff", "--preset", "paper")
    assert on_paper_preset["controller.pidff.kp"] == 50.0
    # --set still wins over the gain set
    assert (
        _run_params("--controller", "pidff", "--set", "controller.pidff.kp=7")[
            "controller.pidff.kp"
        ]
        == 7.0
    )
    # a parameter file's gains are its own unless --gains is given
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump({"controller": {"pidff": {"kp": 3.0}}}))
    assert _run_params("--controller", "pidff", "--params", str(path))["controller.pidff.kp"] == 3.0
    tuned_over_file = _run_params(
        "--controller", "pidff", "--params", str(path), "--gains", "tuned"
    )
    assert tuned_over_file["controller.pidff.kp"] == TUNED["pidff"]["controller.pidff.kp"]


def test_make_sim_uses_the_same_rule(tmp_path: Path) -> None:
    out = {}
    for gains in ("", "paper"):
        target = tmp_path / (gains or "default")
        args = [
            "sim",
            "--controller",
            "bceso",
            "--duration",
            "0.2",
            "--quiet",
            "--out",
            str(target),
        ]
        proc = subprocess.run(
            [sys.executable, "-m", "elhs_lab.cli", *args, *(["--gains", gains] if gains else [])],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 0, proc.stderr
        out[gains] = (
            json.loads((target / "metrics.json").read_text())["gains"],
            flatten(yaml.safe_load((target / "params.yaml").read_text())),
        )
    assert out[""][0] == "tuned" and out["paper"][0] == "paper"
    for key, value in TUNED["bceso"].items():  # gains and configuration entries alike
        assert out[""][1][key] == value
    assert out["paper"][1]["observer.h_source"] == "differentiator"
