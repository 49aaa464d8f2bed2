"""The plant's equations and its RK4 step, as scalar functions of floats.

One source for the physics (eq. 1 and the two-chamber model) used by
:class:`elhs_core.plant.Plant` for integration and for its ground truth. The
functions take the plant's constants as one float tuple (see :func:`pack`).
When numba is installed they are compiled when the first plant is built (cached on
disk); ``ELHS_JIT=0`` runs them as plain Python, with the same results to rounding.
"""

from __future__ import annotations

import importlib.util
import math
import os
from collections.abc import Callable
from typing import Any

__all__ = ["JIT", "advance", "derivatives", "friction", "load", "native", "pack"]

# indices into the constants tuple
TWO, M_INV, AREA, DAMP, BETA, PS, PR, C0, KT, KV, C_L, V0, X_C = range(13)
FRIC, FC, FS_FC, INV_VS, INV_VEPS, SPOOL, STOPS, X_LO, X_HI = range(13, 22)
LOAD, F0, F1, W_LOAD, H, SUBSTEPS = range(22, 28)
AH0, AH1, BH0, AF0, AF1, AF2, AF3, BF0, BF1 = range(28, 37)
IMP_F, IMP_T0, IMP_T1, OVERLAP = range(37, 41)
N_CONSTANTS = 41


def pack(**values: float) -> tuple[float, ...]:
    """The constants tuple from keyword values named as the index constants (lower case)."""
    names = {k: v for k, v in globals().items() if k.isupper() and isinstance(v, int)}
    out = [0.0] * N_CONSTANTS
    seen = set()
    for key, value in values.items():
        idx = names[key.upper()]
        out[idx] = float(value)
        seen.add(idx)
    missing = set(range(N_CONSTANTS)) - seen
    if missing:
        raise ValueError(f"plant constants missing: {sorted(missing)}")
    return tuple(out)


def native(constants: tuple[float, ...]) -> Any:
    """The constants in the form the kernel takes fastest: a float64 array when
    compiled (a tuple of 37 floats costs microseconds to unbox), else the tuple. The
    first call compiles the kernel (or loads it from numba's cache)."""
    _ensure_compiled()
    if JIT:
        import numpy as np

        return np.array(constants, dtype=np.float64)
    return constants


def _load(t: float, c: tuple[float, ...]) -> float:
    """External load force at time t (N): F0 + F1 sin(w t) when on, plus the
    rectangular load impulse IMP_F over [IMP_T0, IMP_T1)."""
    f = c[F0] + c[F1] * math.sin(c[W_LOAD] * t) if c[LOAD] != 0.0 else 0.0
    if c[IMP_F] != 0.0 and c[IMP_T0] <= t < c[IMP_T1]:
        f += c[IMP_F]
    return f


def _friction(v: float, c: tuple[float, ...]) -> float:
    """Coulomb + Stribeck friction, tanh-smoothed (N), zero when switched off."""
    if c[FRIC] == 0.0:
        return 0.0
    r = v * c[INV_VS]
    return (c[FC] + c[FS_FC] * math.exp(-r * r)) * math.tanh(v * c[INV_VEPS])


def _derivatives(
    x: float, v: float, pa: float, pb: float, spool: float, f_load: float, c: tuple[float, ...]
) -> tuple[float, float, float]:
    """(v', pa', pb') of eq. 1 (pa = P_L, pb unused) or of the two-chamber model (P1, P2).

    ``spool`` is the normalised spool position (-1..1); the valve's flow
    coefficient is per rated volt, so ``KT * spool`` is k_t u of eq. 1. With a
    spool overlap OVERLAP (normalised, 0: a critically lapped spool) the metering
    edges open only beyond it: the opening is sign(spool) max(|spool| - OVERLAP, 0).
    """
    if c[OVERLAP] != 0.0:
        opening = abs(spool) - c[OVERLAP]
        spool = 0.0 if opening <= 0.0 else math.copysign(opening, spool)
    if c[TWO] != 0.0:
        if spool >= 0.0:
            a1 = c[PS] - pa
            a2 = pb - c[PR]
        else:
            a1 = pa - c[PR]
            a2 = c[PS] - pb
        k = c[KV] * spool
        q1 = k * math.sqrt(a1) if a1 > 0.0 else 0.0
        q2 = -k * math.sqrt(a2) if a2 > 0.0 else 0.0
        dpl = pa - pb
        leak = c[C0] * dpl
        av = c[AREA] * v
        dx = c[AREA] * (x - c[X_C])
        da = c[BETA] / (c[V0] + dx) * (q1 - av - leak)
        db = c[BETA] / (c[V0] - dx) * (q2 + av + leak)
    else:
        arg = c[PS] - pa if spool >= 0.0 else c[PS] + pa
        ql = c[KT] * spool * math.sqrt(arg) if arg > 0.0 else 0.0
        da = c[C_L] * (ql - c[C0] * pa - c[AREA] * v)
        db = 0.0
        dpl = pa
    dv = (dpl * c[AREA] - c[DAMP] * v - _friction(v, c) - f_load) * c[M_INV]
    return dv, da, db


def _advance(
    x: float,
    v: float,
    pa: float,
    pb: float,
    xs: float,
    xs_rate: float,
    t: float,
    u_n: float,
    c: tuple[float, ...],
) -> tuple[float, float, float, float, float, float]:
    """One control period: SUBSTEPS RK4 steps with the normalised command ``u_n`` held.

    The spool (a linear second-order system) is advanced exactly to each RK4
    stage time; pressures are kept within [P_r, P_s] (two chambers) or
    |P_L| <= P_s, and an end stop holds the rod (inelastic).
    """
    h = c[H]
    hh = 0.5 * h
    h6 = h / 6.0
    n = int(c[SUBSTEPS])
    two = c[TWO] != 0.0
    spool_dyn = c[SPOOL] != 0.0
    for _ in range(n):
        # one load evaluation per sub-step is ample for a load below 10 Hz
        f_load = _load(t + hh, c)
        if spool_dyn:
            xs_mid = c[AH0] * xs + c[AH1] * xs_rate + c[BH0] * u_n
            xs_end = c[AF0] * xs + c[AF1] * xs_rate + c[BF0] * u_n
            rate_end = c[AF2] * xs + c[AF3] * xs_rate + c[BF1] * u_n
            if xs_end > 1.0 or xs_end < -1.0:
                xs_end = 1.0 if xs_end > 0.0 else -1.0
                rate_end = 0.0
            s0 = xs
        else:
            s0 = xs_mid = xs_end = u_n
            rate_end = 0.0
        dv1, da1, db1 = _derivatives(x, v, pa, pb, s0, f_load, c)
        v1 = v
        dv2, da2, db2 = _derivatives(
            x + hh * v1, v + hh * dv1, pa + hh * da1, pb + hh * db1, xs_mid, f_load, c
        )
        v2 = v + hh * dv1
        dv3, da3, db3 = _derivatives(
            x + hh * v2, v + hh * dv2, pa + hh * da2, pb + hh * db2, xs_mid, f_load, c
        )
        v3 = v + hh * dv2
        dv4, da4, db4 = _derivatives(
            x + h * v3, v + h * dv3, pa + h * da3, pb + h * db3, xs_end, f_load, c
        )
        v4 = v + h * dv3
        x += h6 * (v1 + 2.0 * v2 + 2.0 * v3 + v4)
        v += h6 * (dv1 + 2.0 * dv2 + 2.0 * dv3 + dv4)
        pa += h6 * (da1 + 2.0 * da2 + 2.0 * da3 + da4)
        pb += h6 * (db1 + 2.0 * db2 + 2.0 * db3 + db4)
        if two:
            # cavitation and relief keep each chamber within [P_r, P_s]
            pa = min(max(pa, c[PR]), c[PS])
            pb = min(max(pb, c[PR]), c[PS])
        else:
            pa = min(max(pa, -c[PS]), c[PS])
        if c[STOPS] != 0.0:
            if x < c[X_LO]:
                x = c[X_LO]
                v = max(v, 0.0)
            elif x > c[X_HI]:
                x = c[X_HI]
                v = min(v, 0.0)
        xs = xs_end
        xs_rate = rate_end
        t += h
    return x, v, pa, pb, xs, xs_rate


def _compile(fn: Callable[..., Any]) -> Callable[..., Any]:
    import numba

    return numba.njit(cache=True, nogil=True)(fn)


JIT = os.environ.get("ELHS_JIT", "1") != "0" and importlib.util.find_spec("numba") is not None
"""Whether the kernel runs compiled: numba installed and ``ELHS_JIT`` not 0."""
load: Callable[[float, tuple[float, ...]], float] = _load
friction: Callable[[float, tuple[float, ...]], float] = _friction
derivatives: Callable[..., tuple[float, float, float]] = _derivatives
advance: Callable[..., tuple[float, float, float, float, float, float]] = _advance
_compiled = False


def _ensure_compiled() -> None:
    """Compile the kernel on the first :func:`native` (a plant's construction), not at
    import: importing numba costs 0.7 s here, which every process that imports the core
    but steps no plant (controller, EDO, recorder, the orchestrator) paid at start."""
    global load, friction, derivatives, advance, _load, _friction, _derivatives, _advance
    global _compiled
    if _compiled or not JIT:
        return
    _load = _compile(_load)
    _friction = _compile(_friction)
    _derivatives = _compile(_derivatives)
    _advance = _compile(_advance)
    load, friction, derivatives, advance = _load, _friction, _derivatives, _advance
    _compiled = True
