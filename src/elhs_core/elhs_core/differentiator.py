r"""Levant's robust exact differentiator of second order (eq. 35-36, Remark 3).

From sampled position :math:`f` the differentiator estimates position, velocity and
acceleration. In Levant's recursive form (Levant 1998, 2003) for :math:`n = 2`:

.. math::

    \dot z_0 &= v_0 = -\Gamma_1 |z_0 - f|^{2/3} \operatorname{sign}(z_0 - f) + z_1 \\
    \dot z_1 &= v_1 = -\Gamma_2 |z_1 - v_0|^{1/2} \operatorname{sign}(z_1 - v_0) + z_2 \\
    \dot z_2 &= -\Gamma_3 \operatorname{sign}(z_2 - v_1)

with :math:`\Gamma_1 = \lambda_2 L^{1/3}`, :math:`\Gamma_2 = \lambda_1 L^{1/2}` and
:math:`\Gamma_3 = \lambda_0 L`, where :math:`L` bounds :math:`|f^{(3)}|`. The paper's
:math:`(\chi_0, \chi_1, \chi_2)` are :math:`(z_0, z_1, z_2)` here (eq. 36).

Deviation from the paper: eq. 35 prints the exponent 2/3 on the second line as well.
The homogeneous exponents of the second-order differentiator are 2/3, 1/2 and 0, so
1/2 is the default (``second_exponent = 0.5``); the printed 2/3 is kept selectable
(:data:`PAPER_SECOND_EXPONENT`) and treated as a misprint. It still converges, but on
noise-free eq. 37 at ``L = 100`` its residual errors are 1.7 mm/s and 0.58 m/s^2
against 0.2 mm/s and 0.14 m/s^2 with 1/2. The paper also names the second correction
``w1`` where it means ``v1``.

Gains: Levant (2003, Int. J. Control 76(9-10)) gives :math:`\lambda_0..\lambda_5 =
1.1, 1.5, 2, 3, 5, 8` for orders up to 5, i.e. ``(1.1, 1.5, 2.0)`` for order 2; his
later papers (Levant and Livne; Levant's 2019 SMC survey) recommend the larger
sequence 1.1, 1.5, 3, 5, 8, 12, i.e. ``(1.1, 1.5, 3.0)``. The default uses the later,
more conservative set; ``lambdas`` is ``(lambda0, lambda1, lambda2)`` in that order.

Discretisation: explicit Euler. Each call to :meth:`LevantDifferentiator.update`
advances the state by ``dt_s``, split into ``substeps`` equal Euler steps over which
the measurement is held. The returned estimates are the state after the step, i.e.
Euler's estimate for the next sample instant built from samples up to this one. With
``substeps > 1`` the state settles further onto the held sample, so the estimates lag
by up to one sample (noise-free eq. 37, ``L = 100``, 10 substeps: position 9 um
behind, velocity error 0.6 mm/s, acceleration error 0.09 m/s^2).

Choice of ``lipschitz_m_s3`` (default 100 m/s^3). The references need little: eq. 37
has a peak jerk of :math:`0.01 (\pi/2)^3 = 0.039` m/s^3 and a 1 Hz sine of 20 mm
peak-to-peak 2.5 m/s^3. The measured cylinder position is not the reference, though:
after a square step the closed loop moves much faster. A smooth 20 mm step lasting
0.2 s (7th-order polynomial, peak velocity 219 mm/s) has a peak jerk of 131 m/s^3, one
lasting 0.1 s (438 mm/s) 1050 m/s^3. ``L`` trades noise for lag. Measured at 1 kHz
with 1 um Gaussian noise and 7.6 um quantisation (the 16-bit, 50 cm SXM30 channel),
errors against the truth at the next sample, over 2-20 s of eq. 37 (RMS averaged and
max over 5 noise seeds) and the maximum velocity error over a smooth 20 mm step:

=========  ==================  ====================  ============  ============
``L``      eq. 37 velocity     eq. 37 acceleration   step 0.2 s    step 0.1 s
m/s^3      RMS / max, mm/s     RMS / max, mm/s^2     max, mm/s     max, mm/s
=========  ==================  ====================  ============  ============
10         0.32 / 1.2          25 / 98               200 (lost)    376 (lost)
100        0.97 / 3.6          159 / 575             8.7           412 (lost)
1000       2.8 / 11.9          948 / 3325            10.1          16
=========  ==================  ====================  ============  ============

"Lost" means the jerk bound was violated and the estimate fell behind by most of the
peak velocity. Noise-free, the residual errors come from the sampling: velocity about
``2 L dt^2`` and acceleration about ``1.3 L dt`` (0.2 mm/s and 135 mm/s^2 at
``L = 100``), the latter the chattering of the discontinuous last line.
``L = 100`` follows motions as brisk as a 0.2 s, 20 mm step to within 4 % of its peak
velocity while the noise-induced velocity error stays near 1 mm/s RMS. Its
acceleration estimate only means something for motions well above 0.1 m/s^2; for
eq. 37 alone (peak acceleration 25 mm/s^2) no ``L`` gets a usable one from this sensor.
For slow references only, ``L = 10`` cuts the velocity noise by a factor of three.
One update costs about 1.2 us in CPython 3.11 with ``substeps = 1``; the Euler
iteration stayed bounded up to ``L = 1e6`` m/s^3 at 1 kHz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from elhs_core import schema
from elhs_core.schema import param

__all__ = [
    "LEVANT_LAMBDAS_2003",
    "LEVANT_LAMBDAS_REVISED",
    "LEVANT_SECOND_EXPONENT",
    "PAPER_SECOND_EXPONENT",
    "LevantDifferentiator",
    "LevantParams",
]

LEVANT_LAMBDAS_2003: tuple[float, float, float] = (1.1, 1.5, 2.0)
"""``(lambda0, lambda1, lambda2)`` from Levant (2003) for a second-order differentiator."""

LEVANT_LAMBDAS_REVISED: tuple[float, float, float] = (1.1, 1.5, 3.0)
"""``(lambda0, lambda1, lambda2)`` from Levant's later, revised recommendation (default)."""

LEVANT_SECOND_EXPONENT = 0.5
"""Homogeneous exponent of the second line (Levant), the default."""

PAPER_SECOND_EXPONENT = 2.0 / 3.0
"""Exponent printed on the second line of eq. 35; a misprint, kept for the paper preset."""


@dataclass(frozen=True)
class LevantParams:
    """Parameters of the second-order Levant differentiator.

    Attributes:
        lipschitz_m_s3: bound ``L`` on the third derivative of the position, m/s^3.
        lambdas: ``(lambda0, lambda1, lambda2)``; each > 0.
        second_exponent: exponent of the second line, in (0, 1); 0.5 is Levant's,
            2/3 the paper's printed value.
        dt_s: sample period, s.
        substeps: Euler steps per sample, the measurement held over them.
    """

    SECTION: ClassVar[str] = "differentiator"

    lipschitz_m_s3: float = param(
        100.0, "bound L on the third derivative of the position (eq. 35)", "m/s^3", gt=0
    )
    lambdas: tuple[float, float, float] = param(
        LEVANT_LAMBDAS_REVISED, "(lambda0, lambda1, lambda2) of eq. 35", gt=0
    )
    second_exponent: float = param(
        LEVANT_SECOND_EXPONENT,
        "exponent of eq. 35's second line: 0.5 Levant's, 2/3 the paper's misprint",
        gt=0,
        lt=1,
    )
    dt_s: float = param(0.001, "sample period; must equal 1 / loop.rate_hz", "s", gt=0)
    substeps: int = param(1, "Euler steps per sample, the measurement held over them", ge=1)

    def __post_init__(self) -> None:
        schema.validate(self)

    @property
    def gains(self) -> tuple[float, float, float]:
        """``(Gamma1, Gamma2, Gamma3)`` of eq. 35 from ``L`` and the lambdas."""
        lam0, lam1, lam2 = self.lambdas
        lip = float(self.lipschitz_m_s3)
        return (lam2 * lip ** (1.0 / 3.0), lam1 * math.sqrt(lip), lam0 * lip)


class LevantDifferentiator:
    """Discrete second-order Levant differentiator; scalar pure-Python state.

    Call :meth:`reset` with the first measurement, then :meth:`update` once per sample.
    A non-finite measurement is ignored: the state is held, the current estimates are
    returned and :attr:`last_sample_valid` is ``False`` until the next finite sample.
    Should the state itself ever overflow, it restarts at the measurement (counted in
    :attr:`restarts`), so finite input never yields NaN or Inf.
    """

    __slots__ = (
        "_dt",
        "_exp2",
        "_g1",
        "_g2",
        "_g3",
        "_params",
        "_substeps",
        "_z0",
        "_z1",
        "_z2",
        "last_sample_valid",
        "restarts",
    )

    def __init__(self, params: LevantParams | None = None) -> None:
        self._params = LevantParams() if params is None else params
        g1, g2, g3 = self._params.gains
        self._g1 = g1
        self._g2 = g2
        self._g3 = g3
        self._exp2 = float(self._params.second_exponent)
        self._substeps = self._params.substeps
        self._dt = float(self._params.dt_s) / self._substeps
        self._z0 = 0.0
        self._z1 = 0.0
        self._z2 = 0.0
        self.last_sample_valid = True
        self.restarts = 0

    @property
    def params(self) -> LevantParams:
        """The parameters in use."""
        return self._params

    @property
    def state(self) -> tuple[float, float, float]:
        """Current ``(position m, velocity m/s, acceleration m/s^2)`` estimates."""
        return (self._z0, self._z1, self._z2)

    def reset(
        self, position_m: float, velocity_m_s: float = 0.0, acceleration_m_s2: float = 0.0
    ) -> None:
        """Restart the estimates at the given values (non-finite values become 0)."""
        self._z0 = position_m if math.isfinite(position_m) else 0.0
        self._z1 = velocity_m_s if math.isfinite(velocity_m_s) else 0.0
        self._z2 = acceleration_m_s2 if math.isfinite(acceleration_m_s2) else 0.0
        self.last_sample_valid = math.isfinite(position_m)

    def update(self, position_m: float) -> tuple[float, float, float]:
        """Advance one sample with measured position (m); return the new estimates.

        Returns ``(position m, velocity m/s, acceleration m/s^2)``.
        """
        if not math.isfinite(position_m):
            self.last_sample_valid = False
            return (self._z0, self._z1, self._z2)
        self.last_sample_valid = True
        z0 = self._z0
        z1 = self._z1
        z2 = self._z2
        g1 = self._g1
        g2 = self._g2
        g3 = self._g3
        p = self._exp2
        h = self._dt
        copysign = math.copysign
        for _ in range(self._substeps):
            e0 = z0 - position_m
            v0 = z1 - copysign(g1 * abs(e0) ** (2.0 / 3.0), e0)
            e1 = z1 - v0
            v1 = z2 - copysign(g2 * abs(e1) ** p, e1)
            e2 = z2 - v1
            z0 += h * v0
            z1 += h * v1
            if e2 > 0.0:
                z2 -= h * g3
            elif e2 < 0.0:
                z2 += h * g3
        if not math.isfinite(z0 + z1 + z2):
            self.restarts += 1
            z0, z1, z2 = position_m, 0.0, 0.0
        self._z0 = z0
        self._z1 = z1
        self._z2 = z2
        return (z0, z1, z2)
