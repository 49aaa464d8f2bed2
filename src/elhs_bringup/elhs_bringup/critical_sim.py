"""``critical_path_sim``: :mod:`elhs_bringup.critical_path` with the simulated plant."""

import sys

from elhs_bringup.critical_path import main_sim

if __name__ == "__main__":
    sys.exit(main_sim())
