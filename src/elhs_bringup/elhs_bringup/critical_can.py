"""``critical_path_can``: :mod:`elhs_bringup.critical_path` with the CAN bridge."""

import sys

from elhs_bringup.critical_path import main_can

if __name__ == "__main__":
    sys.exit(main_can())
