"""The stats files of a run folder: what each node said it sent and counted.

Each node writes ``stats/<program>.json`` at exit (``stats/<program>.<node>.json`` when
several nodes share a process), with its fully qualified name under ``"node"``; a node
is therefore found by its name, never by the file's.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

__all__ = ["PLANT_NODES", "node_stats", "read_stats"]

PLANT_NODES = ("/plant_sim", "/daq_bridge")  # whichever is the plant of the run


def read_stats(run_dir: Path) -> list[dict[str, Any]]:
    """Every readable stats file of ``run_dir`` (a bag folder or a file in it)."""
    folder = run_dir if run_dir.is_dir() else run_dir.parent
    out = []
    for f in sorted((folder / "stats").glob("*.json")):
        try:
            out.append(json.loads(f.read_text()))
        except (OSError, ValueError):  # a node killed while writing it
            continue
    return out


def node_stats(stats: Iterable[Mapping[str, Any]], *names: str) -> dict[str, Any]:
    """The stats of the first node whose name ends with one of ``names`` ({} if none)."""
    return next((dict(s) for s in stats if str(s.get("node", "")).endswith(names)), {})
