"""``elhs-analyze`` on bags of the suite's own lockstep runs (tests/analysis/conftest.py).

* two runs -> report, figures, Table-4 table with the best value marked; the metrics are
  the offline runner's for the same parameters (a lockstep run is bit-identical to it);
* the fixed-layout bulk read equals the rosbags decoder on every message;
* ``verify``: the core re-computes every recorded command bit for bit; ``rerun`` with
  other gains differs and its closed-loop run is marked simulated;
* a file cut short is read to its last complete chunk, with a warning of how much;
* garbage, an empty bag, a bag without control topics: one line, exit 2;
* a bench-like bag (no ``truth``, a ``bridge_status`` topic) is analysed all the same;
* a real-time run of the default (composed) layout has its plant clock and its trace;
* the HTML report in a real browser (chromium-headless-shell): its screenshot shows the
  figures (not blank).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from browser import screenshot
from conftest import Bags, analyze, record
from mcap.reader import make_reader
from mcap.writer import Writer

from elhs_core.runner import run_closed_loop
from elhs_lab.analysis.analyze import analyze_run, load_run
from elhs_lab.bags.bag import BagDecoder, read_records
from elhs_lab.bags.table import _flatten, read_bag


@pytest.fixture(scope="module")
def report(bags: Bags, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("report")
    proc = analyze(str(bags.pid), str(bags.gismc), "--out", str(out))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out, proc.stdout


def test_report_of_two_runs(report: tuple[Path, str]) -> None:
    out, stdout = report
    last = stdout.strip().splitlines()[-1]
    assert Path(last) == out / "report.html" and Path(last).stat().st_size > 50_000
    html = Path(last).read_text()
    assert html.count("data:image/png;base64,") >= 2  # one page per run, embedded
    assert "git revision" in html and "Parameters (from the bag" in html
    assert "src=" not in html.replace('src="data:image/png;base64,', "")  # self-contained
    tab = json.loads((out / "table.json").read_text())
    # grouped by trajectory: the two runs have different ones
    assert sorted(e["trajectory"] for e in tab["experiments"]) == ["sine", "square"]
    assert "| square | RMSE (mm) |" in (out / "table.md").read_text()
    runs = json.loads((out / "runs.json").read_text())
    gismc = next(r for r in runs if r["controller"] == "gismc_ppc")
    assert len(gismc["steps"]) == 2 and all(0 < s["settling_s"] < 0.5 for s in gismc["steps"])
    pid = next(r for r in runs if r["controller"] == "pid")
    obs = pid["observer_error"]  # against the simulator's truth
    assert {"position", "velocity", "disturbance"} <= set(obs) and obs["velocity"]["rms"] > 0
    assert pid["loop"]["sequence"]["/elhs/state"]["missing"] == 0
    assert pid["loop"]["missing_messages"] == 0
    assert (out / "figures" / "run_1.png").stat().st_size > 20_000


def test_best_value_of_each_row_is_marked(bags: Bags, tmp_path: Path) -> None:
    # the same run twice under two names: every row is a tie, both marked; a worse copy
    # (another trajectory group would not compare) is not
    from elhs_lab.analysis.analyze import table

    a, b = load_run(bags.gismc), load_run(bags.gismc)
    for r in (a, b):
        analyze_run(r)
    b.label = "worse"
    b.results["metrics"]["rmse_mm"] *= 2
    rows = {row["key"]: row for row in table([a, b])["experiments"][0]["rows"]}
    assert rows["rmse_mm"]["best"] == [a.label]
    assert set(rows["max_abs_error_mm"]["best"]) == {a.label, "worse"}


def test_metrics_agree_with_the_offline_runner(bags: Bags) -> None:
    for bag in (bags.pid, bags.gismc):
        run = load_run(bag)
        got = analyze_run(run)["metrics"]
        offline = run_closed_loop(run.params).metrics.as_dict_mm()
        for key in ("rmse_mm", "max_abs_error_mm", "mean_abs_error_mm", "control_effort",
                    "chattering", "diverged"):  # fmt: skip
            assert got[key] == offline[key], (bag.name, key, got[key], offline[key])
        for key in ("time_outside_ppf_s", "duration_s"):
            assert got[key] == pytest.approx(offline[key], abs=1e-9), key


def test_bulk_read_equals_the_decoder(bags: Bags) -> None:
    contents = read_bag(bags.pid)
    decoder = BagDecoder()
    per: dict[str, list[object]] = {}
    for topic, type_name, _, data, schema in read_records(bags.pid):
        per.setdefault(topic, []).append(decoder.decode(topic, type_name, data, schema))
    bulk = [t for t in contents.topics.values() if t.bulk]
    assert {t.name for t in bulk} >= {"/elhs/state", "/elhs/command", "/elhs/status"}
    for t in bulk:
        msgs = per[t.name]
        assert t.count == len(msgs)
        for key, col in t.columns.items():
            want = [_flatten(m)[key] for m in msgs]
            if col.dtype == object:
                assert list(col) == want, (t.name, key)
            else:
                assert np.array_equal(np.array(want, dtype=col.dtype).view(np.uint8),
                                      col.view(np.uint8)), (t.name, key)  # fmt: skip


def test_verify_is_bit_exact(bags: Bags, tmp_path: Path) -> None:
    from elhs_lab.analysis.rerun import verify

    proc = analyze("verify", str(bags.pid), "--json", str(tmp_path / "v.json"))
    assert proc.returncode == 0 and "bit-identical" in proc.stdout, proc.stdout + proc.stderr
    for result in (json.loads((tmp_path / "v.json").read_text()), verify(load_run(bags.gismc))):
        assert result["bit_identical"] and result["compared"] == 1500, result
        assert result["estimate_fields_differing"] == 0


def test_rerun_other_gains_and_closed_loop(bags: Bags, tmp_path: Path) -> None:
    proc = analyze("rerun", str(bags.pid), "--set", "controller.pid.kp=40", "--closed-loop",
                   "--out", str(tmp_path))  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.loads((tmp_path / "open_loop.json").read_text())
    assert summary["difference_max_abs_v"] > 0 and summary["rerun"]["samples"] == 1500
    html = Path(proc.stdout.strip().splitlines()[-1]).read_text()
    assert "SIMULATED" in html and "Open loop" in html


def _cut(bag: Path, dest: Path, fraction: float) -> Path:
    dest.mkdir()
    src = next(bag.glob("*.mcap"))
    data = src.read_bytes()
    (dest / src.name).write_bytes(data[: int(len(data) * fraction)])
    return dest


def test_truncated_bag_is_read_to_its_last_chunk(bags: Bags, tmp_path: Path) -> None:
    cut = _cut(bags.pid, tmp_path / "cut", 0.6)
    proc = analyze(str(cut), "--out", str(tmp_path / "out"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "the bag was not closed" in proc.stdout and "MB of the file" in proc.stdout
    run = load_run(cut)
    contents = run.contents
    assert contents is not None and not contents.complete
    # everything up to the end of the last chunk that the cut left whole was read
    with open(next(bags.pid.glob("*.mcap")), "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    cut_size = contents.bytes_total
    whole = [
        c.chunk_start_offset + c.chunk_length
        for c in summary.chunk_indexes
        if c.chunk_start_offset + c.chunk_length <= cut_size
    ]
    assert whole and contents.bytes_read >= max(whole), (contents.bytes_read, max(whole))
    assert 200 < run.series["t_s"].size < 1500


def _write_mcap(path: Path, topics: dict[str, tuple[str, str, list[bytes]]]) -> None:
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        for n, (topic, (type_name, definition, msgs)) in enumerate(topics.items()):
            sid = w.register_schema(type_name, "ros2msg", definition.encode())
            cid = w.register_channel(topic, "cdr", sid)
            for k, data in enumerate(msgs):
                w.add_message(cid, 1000 * (k + 1) + n, data, 1000 * (k + 1) + n, k)
        w.finish()


@pytest.mark.parametrize("case", ["garbage", "empty_folder", "empty_bag", "no_control_topics"])
def test_unusable_bags_give_one_line_and_exit_2(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / case
    bag.mkdir()
    what = {
        "garbage": "not an MCAP file",
        "empty_folder": "not a bag",
        "empty_bag": "empty bag",
        "no_control_topics": "no control topics",
    }[case]
    if case == "garbage":
        (bag / "x_0.mcap").write_bytes(os.urandom(5000))
    elif case == "empty_bag":
        _write_mcap(bag / "x_0.mcap", {})
    elif case == "no_control_topics":
        string = b"\x00\x01\x00\x00" + b"\x03\x00\x00\x00hi\x00"
        _write_mcap(bag / "x_0.mcap", {"/chatter": ("std_msgs/msg/String", "string data",
                                                    [string] * 3)})  # fmt: skip
    from elhs_lab.analysis.analyze import main

    assert main([str(bag), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(bag) in lines[0] and what in lines[0], err


def test_bench_bag_without_truth_with_bridge_status(bags: Bags, tmp_path: Path) -> None:
    """As the hardware bridge will record: no truth, an extra bridge_status topic."""
    bag = tmp_path / "bridge"
    bag.mkdir()
    topics: dict[str, tuple[str, str, list[bytes]]] = {}
    from elhs_lab.bags.bag import read_metadata_records

    for topic, type_name, _, data, schema in read_records(bags.pid):
        if topic in ("/elhs/truth", "/clock"):
            continue
        topics.setdefault(topic, (type_name, schema.decode(), []))[2].append(data)
    status = b"\x00\x01\x00\x00" + b"\x01\x00\x00\x00"
    topics["/elhs/bridge_status"] = ("elhs_msgs/msg/BridgeStatusX", "uint32 frames", [status] * 5)
    path = bag / "bridge_0.mcap"
    meta = read_metadata_records(bags.pid)["elhs_run"]
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        ids = {}
        for n, (topic, (type_name, definition, msgs)) in enumerate(topics.items()):
            sid = w.register_schema(type_name, "ros2msg", definition.encode())
            ids[topic] = w.register_channel(topic, "cdr", sid)
            for k, data in enumerate(msgs):
                w.add_message(ids[topic], 1_000_000 * (k + 1) + n, data, 0, k)
        w.add_metadata("elhs_run", meta)
        w.finish()
    proc = analyze(str(bag), "--out", str(tmp_path / "out"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    runs = json.loads((tmp_path / "out" / "runs.json").read_text())
    assert runs[0]["observer_error"] == {} and runs[0]["samples"] == 1500
    assert any("bridge_status" in n for n in runs[0]["notes"])
    assert runs[0]["topics"]["/elhs/bridge_status"]["messages"] == 5


@pytest.mark.realtime
def test_real_time_composed_run_has_its_loop_clock_and_trace(bags: Bags, tmp_path: Path) -> None:
    """A real-time run in the default layout (plant, EDO, controller in one process: the
    stats files are <program>.<node>.json): the plant's clock and the trace of where the
    state -> command time went are in the loop statistics."""
    run = record(bags.env, tmp_path / "runs", "--mode", "realtime", "--controller", "pid",
                 "--duration", "1.5")  # fmt: skip
    assert (run / "stats" / "critical_path_sim.plant_sim.json").is_file()
    proc = analyze(str(run), "--out", str(tmp_path / "out"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    loop = json.loads((tmp_path / "out" / "runs.json").read_text())[0]["loop"]
    assert loop["plant_clock"]["steps"] == 1500
    assert 0.0 < loop["plant_clock"]["fresh_command_ratio"] <= 1.0
    trace = loop["trace"]
    assert trace["samples"] >= 1400 and 0 <= trace["late_commands"] <= trace["samples"]
    assert set(trace["segment_p99_us"]) == {
        "plant_to_edo", "edo_to_controller", "controller_law", "controller_to_plant"
    }  # fmt: skip
    assert all(v >= 0.0 for v in trace["segment_p99_us"].values())


def test_report_screenshot_shows_the_figures(report: tuple[Path, str], tmp_path: Path) -> None:
    out, _ = report
    shot = screenshot(out / "report.html", tmp_path / "report.png", tmp_path / "profile")
    if shot is None:
        pytest.skip("no chromium-headless-shell here: apt-get install chromium-headless-shell")
    shutil.copy(shot, out / "report_screenshot.png")  # for a person to look at
    from matplotlib.image import imread

    img = imread(str(shot))[..., :3]
    assert img.shape[0] >= 2000 and img.shape[1] >= 1100
    lower = img[1200:, :, :]  # the overlays and the first run's page are down there
    non_white = float(np.mean(np.any(lower < 0.9, axis=2)))
    colored = float(np.mean(np.ptp(lower, axis=2) > 0.25))  # plot lines are colored
    assert non_white > 0.02 and colored > 0.002, (non_white, colored)
    assert float(img.std()) > 0.05
