"""The servo valve's second-order spool model, discretised exactly.

One model for the simulator's spool and for the valve model that ``gismc_ppc``'s
observer carries: y'' = w^2 (u - y) - 2 zeta w y'.
"""

from __future__ import annotations

import numpy as np

__all__ = ["second_order_zoh"]


def second_order_zoh(
    w: float, zeta: float, dt: float
) -> tuple[tuple[float, float, float, float], tuple[float, float]]:
    """Exact zero-order-hold step over ``dt``: (Phi row-major, Gamma) for (y, y')."""
    a = np.array([[0.0, 1.0, 0.0], [-w * w, -2.0 * zeta * w, w * w], [0.0, 0.0, 0.0]])
    from scipy.linalg import expm  # here: scipy.linalg costs 0.5 s to import

    e = expm(a * dt)
    phi = (float(e[0, 0]), float(e[0, 1]), float(e[1, 0]), float(e[1, 1]))
    return phi, (float(e[0, 2]), float(e[1, 2]))
