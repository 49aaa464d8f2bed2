"""The git revision of the workspace, as runs, bags and benchmarks record it."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

__all__ = ["git_revision"]


def git_revision(root: Path | None = None) -> str:
    """The HEAD commit (``-dirty`` when tracked files changed); ``unknown`` without git."""
    root = root or Path(os.environ.get("ELHS_ROOT", "."))
    try:
        rev = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return rev + ("-dirty" if dirty else "")
