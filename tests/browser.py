"""A page in a real browser (Debian's chromium-headless-shell): its screenshot, for the
tests of the reports a person looks at."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

BROWSER = next(
    (b for b in ("chromium-headless-shell", "chromium") if shutil.which(b) is not None), None
)


def screenshot(page: Path, shot: Path, profile: Path, window: str = "1200,2600") -> Path | None:
    """``page`` rendered into ``shot`` (PNG); None, the test skipped, where no browser is
    installed (CI installs one: there its absence fails)."""
    if BROWSER is None:
        if os.environ.get("CI"):
            pytest.fail("chromium-headless-shell is not installed (.ci/run installs it)")
        return None
    proc = subprocess.run(
        [BROWSER, "--headless", "--no-sandbox", "--disable-gpu",
         "--disable-background-networking", "--disable-component-update", "--no-first-run",
         "--disable-sync", "--disable-extensions", "--hide-scrollbars",
         "--proxy-server=http://127.0.0.1:9",  # should anything try the network: loopback
         f"--user-data-dir={profile}", f"--window-size={window}",
         f"--screenshot={shot}", page.as_uri()],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert shot.is_file(), proc.stdout + proc.stderr
    return shot
