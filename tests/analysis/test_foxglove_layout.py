"""config/foxglove_layout.json: valid JSON, every panel of the layout is configured, and
every plotted path names a field of the message type recorded on that topic."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
TOPIC_TYPES = {
    "/elhs/state": "CylinderState",
    "/elhs/status": "ControllerStatus",
    "/elhs/command": "ValveCommand",
    "/elhs/estimate": "ObserverEstimate",
    "/elhs/truth": "PlantGroundTruth",
}


def _fields(msg: str) -> set[str]:
    text = (ROOT / "src" / "elhs_msgs" / "msg" / f"{msg}.msg").read_text()
    out = set()
    for line in text.splitlines():
        line = line.split("#")[0].strip()
        m = re.match(r"^[\w/]+(?:\[\d*\])?\s+(\w+)$", line)
        if m:
            out.add(m.group(1))
    return out


def _leaves(node: Any) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _leaves(node["first"]) + _leaves(node["second"])


def test_layout_panels_and_paths() -> None:
    doc = json.loads((ROOT / "config" / "foxglove_layout.json").read_text())
    panels = _leaves(doc["layout"])
    assert set(panels) == set(doc["configById"])
    plots = [p for p in panels if p.startswith("Plot!")]
    assert {
        "Plot!position",
        "Plot!error",
        "Plot!command",
        "Plot!pressures",
        "Plot!estimate",
    } <= set(plots)
    for name in plots:
        for path in doc["configById"][name]["paths"]:
            topic, _, field = path["value"].partition(".")
            assert field in _fields(TOPIC_TYPES[topic]), path["value"]
