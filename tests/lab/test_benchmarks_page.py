"""The generated benchmark page: every measured key shows, nothing is invented."""

from __future__ import annotations

import json
from pathlib import Path

from elhs_lab.perf.page import main, render

RESULTS = {
    "control_step_us_median": 41.26,
    "control_step_us_p99": 60.0,
    "control_step_us": {"pid": {"median": 5.0, "p99": 7.5, "max": 30.0, "samples": 1.0}},
    "plant_kernel_compiled": True,
    "core_bench_context": {"python": "3.11.7", "git_revision": "abc1234"},
    "state_to_command_latency_us_p99": 987.65,
    "cpu_percent_per_process": {"plant_sim": 50.0, "edo_controller": 41.5},
    "suite_variants": {"separate_processes": {"fresh_command_ratio": 0.98123}},
    "layouts": {
        "none": {
            "fresh_command_ratio": 0.9512,
            "cpu_percent_total": 140.2,
            "trace": {
                "samples": 9999,
                "late_commands": 488,
                "segments_us": {
                    "plant_to_edo": {"p50": 239.0, "p99": 1363.0},
                    "edo_to_controller": {"p50": 258.0, "p99": 1556.0},
                    "controller_law": {"p50": 35.0, "p99": 157.0},
                    "controller_to_plant": {"p50": 262.0, "p99": 1277.0},
                },
                "largest_segment_of_late": {
                    "plant_to_edo": 0.25,
                    "edo_to_controller": 0.34,
                    "controller_law": 0.0,
                    "controller_to_plant": 0.41,
                },
            },
        },
        "all": {"fresh_command_ratio": 1.0, "trace": {"error": "no complete trace"}},
    },
    "pingpong_variants": {
        "processes_bounded": {
            "layout": "processes",
            "message": "bounded",
            "datasharing_allowed": True,
            "rtt_us_p50": 301.5,
            "rtt_us_p99": 702.25,
            "rtt_us_max": 1999.0,
            "lost": 0,
            "datasharing_segments": 2,
        },
        "one_process_unbounded": {"error": "ping exited 1"},
    },
}


def test_page_shows_each_measured_value_and_where_it_came_from() -> None:
    page = render(RESULTS)
    assert "do not edit by hand" in page
    assert "| 41.3 | us | `control_step_us_median` |" in page
    assert "| 987.6 | us | `state_to_command_latency_us_p99` |" in page
    assert "plant_sim 50, edo_controller 41.5" in page
    assert "| `pid` | 5.0 | 7.5 | 30.0 |" in page
    assert "| separate_processes |" in page and "0.981" in page
    assert "git_revision = abc1234" in page
    # the layouts: one row each, and the trace of those that have one
    assert "| none | " in page and "0.951" in page and "140.2" in page
    assert "| none | 488 of 9999 | 239.0 / 1363.0 |" in page
    assert "controller -> plant 41 %" in page and "control law 0 %" not in page
    assert "| all | " in page and "| all | 0 of" not in page
    # the floor by transport, and a variant that failed says so
    assert "| processes_bounded | two | bounded | yes | 301.5 / 702.2 / 1999.0 | 0 | 2 |" in page
    assert "| one_process_unbounded | | | | ping exited 1 | | |" in page
    # keys that were not measured get no row
    assert "plant_step_us_median" not in page and "rmse_lockstep_mm" not in page


def test_empty_results_say_so_and_cli_renders_a_file(tmp_path: Path) -> None:
    assert render({}).count("Not measured yet: run `make bench`.") == 2
    src = tmp_path / "bench.json"
    src.write_text(json.dumps(RESULTS))
    assert main([str(src), str(tmp_path / "page.md")]) == 0
    assert (tmp_path / "page.md").read_text() == render(RESULTS)


def test_the_repeated_real_time_runs_and_their_stalls_show() -> None:
    results = {
        "realtime_30s_runs": 10,
        "realtime_30s_runs_clean": 9,
        "realtime_30s_stalls": 41,
        "realtime_30s_longest_stall_ms": 131.2,
        "realtime_30s_stall_causes": {"host": 30, "blocked": 11},
        "realtime_30s_host_steal_s": 1.234,
        "realtime_30s_runs_detail": [
            {"exit_status": 0, "stalls": 3, "longest_stall_ms": 12.0,
             "stall_causes": {"host": 3}, "host_steal_s": 0.05},
            {"exit_status": 4, "stalls": 38, "longest_stall_ms": 131.2,
             "stall_causes": {"host": 27, "blocked": 11}, "host_steal_s": 1.184},
        ],
    }  # fmt: skip
    page = render(results)
    assert "| of them, exit 0 | 9 |" in page
    assert "| the longest stall | 131.2 | ms |" in page
    assert "| 2 | 4 | 38 | 131.2 | blocked 11, host 27 | 1.184 |" in page
