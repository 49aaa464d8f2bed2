"""The ``elhs-analyze`` command (``python -m elhs_lab.analysis.cli``): ``verify`` and
``rerun`` go to :mod:`elhs_lab.analysis.rerun`, anything else (``[report] BAG ...``) to the
report of :mod:`elhs_lab.analysis.analyze`. Apart from both, so that neither imports the other's
command line."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from elhs_lab.analysis import analyze, rerun

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if args and args[0] in ("verify", "rerun"):
        return rerun.main(args)
    return analyze.main(args)


if __name__ == "__main__":
    sys.exit(main())
