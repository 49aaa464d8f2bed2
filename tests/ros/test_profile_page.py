"""elhs_bringup.profile: py-spy frames sorted into categories, and the page of a result."""

from __future__ import annotations

from pathlib import Path

from elhs_bringup.profile import _aggregate, categorize, render


def test_frames_fall_into_their_category() -> None:
    assert categorize("Publisher.publish (rclpy/publisher.py:70)").startswith("rclpy publish")
    assert categorize("spin_nodes (elhs_ros/node.py:335)").startswith("executor")
    assert categorize("Plant.step (elhs_core/plant.py:269)").startswith("the algorithms")
    assert categorize("Node.count_publishers (rclpy/node.py:2144)").startswith("graph")
    assert categorize("Writer.add_message (mcap/writer.py:219)").startswith("bag writing")
    assert categorize("fill_state (elhs_ros/convert.py:40)").startswith("message conversion")
    assert categorize("loads (json/__init__.py:346)") == "other Python"


def test_raw_samples_and_the_page(tmp_path: Path) -> None:
    raw = tmp_path / "p.txt"
    raw.write_text(
        "<module> (x:1);spin_nodes (elhs_ros/node.py:335) 30\n"
        "<module> (x:1);PlantSimNode._tick (elhs_plant_sim/plant_node.py:9);"
        "Publisher.publish (rclpy/publisher.py:70) 60\n"
        "<module> (x:1);Plant.step (elhs_core/plant.py:269) 10\n"
    )
    agg = _aggregate(raw)
    assert agg["samples"] == 100
    cats = agg["categories"]
    assert cats["rclpy publish (serialization + DDS write, native)"] == 0.6
    assert next(iter(cats)).startswith("rclpy publish")  # largest first
    assert agg["top_frames"][0] == ["Publisher.publish (rclpy/publisher.py:70)", 0.6]
    result = {
        "config": {"layouts": ["all"], "sample_s": 6.0},
        "all": {
            "total_cpu_percent": 67.3,
            "processes": {
                "critical_path_sim": {
                    "cpu_percent": 45.5,
                    "threads_cpu_percent": {"main (Python)": 40.2, "dds.ev.0": 4.8, "x": 0.1},
                    "python_main_thread": agg,
                }
            },
        },
    }
    page = render(result)
    assert "## Layout `all`: 67.3 % of one core in total" in page
    assert "### critical_path_sim: 45.5 %" in page
    assert "| main (Python) | 40.2 |" in page and "| x |" not in page  # < 0.5 % left out
    assert "| rclpy publish (serialization + DDS write, native) | 60.0 % |" in page
