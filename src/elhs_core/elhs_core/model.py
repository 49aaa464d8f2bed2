"""Nominal cylinder model of eq. 1-3 with the parameters of Table 1.

The plant simulator, the observer and the model-based controllers all read
this one parameter set; the simulator adds its realism terms on top.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

from elhs_core import schema
from elhs_core.errors import ParameterError
from elhs_core.schema import param

__all__ = ["ModelParams", "hydraulic_natural_frequency_hz", "nominal_g", "nominal_h"]


@dataclass(frozen=True)
class ModelParams:
    """Table 1, SI units (the paper's MPa and mm converted)."""

    SECTION: ClassVar[str] = "model"

    mass_kg: float = param(4.5, "moving mass m (Table 1)", "kg", gt=0)
    viscous_damping_n_s_m: float = param(450.0, "viscous damping B (Table 1)", "N s/m", ge=0)
    area_m2: float = param(4.0e-4, "piston area A (Table 1)", "m^2", gt=0)
    bulk_modulus_pa: float = param(1.25e9, "effective bulk modulus beta_e (Table 1)", "Pa", gt=0)
    valve_gain_m3_s_v_sqrt_pa: float = param(
        3.2e-8, "valve flow gain k_q (Table 1)", "m^3/(s V sqrt(Pa))", gt=0
    )
    supply_pressure_pa: float = param(16.0e6, "supply pressure P_s (Table 1)", "Pa", gt=0)
    return_pressure_pa: float = param(0.1e6, "return pressure P_r", "Pa", ge=0)
    control_volume_m3: float = param(6.0e-5, "control volume V_c (Table 1)", "m^3", gt=0)
    leakage_m5_n_s: float = param(1.2e-11, "leakage coefficient C_t (Table 1)", "m^5/(N s)", ge=0)

    def __post_init__(self) -> None:
        schema.validate(self)
        if self.return_pressure_pa >= self.supply_pressure_pa:
            raise ParameterError(
                "model.return_pressure_pa",
                self.return_pressure_pa,
                f"must be < model.supply_pressure_pa ({self.supply_pressure_pa})",
            )

    @cached_property
    def c_h(self) -> float:
        """4 beta_e A / (V_c m), the common factor of h and g in eq. 3 (1/(kg m^2)... SI)."""
        return 4.0 * self.bulk_modulus_pa * self.area_m2 / (self.control_volume_m3 * self.mass_kg)

    @cached_property
    def flow_feedforward_v_s_m(self) -> float:
        """A / (k_t sqrt(P_s)): the valve voltage per unit piston speed at no load."""
        return self.area_m2 / (self.valve_gain_m3_s_v_sqrt_pa * math.sqrt(self.supply_pressure_pa))


def hydraulic_natural_frequency_hz(p: ModelParams) -> float:
    """omega_h = sqrt(4 beta_e A^2 / (V_c m)) of eq. 2, in Hz (about 274 Hz for Table 1)."""
    return math.sqrt(p.c_h * p.area_m2) / (2.0 * math.pi)


def nominal_h(p: ModelParams, velocity: float, acceleration: float, load_pressure: float) -> float:
    """h(eps2, eps3) of eq. 3: -c C0 P_L - c A eps2 - (B / m) eps3, c = 4 beta_e A / (V_c m)."""
    c = p.c_h
    return (
        -c * p.leakage_m5_n_s * load_pressure
        - c * p.area_m2 * velocity
        - p.viscous_damping_n_s_m / p.mass_kg * acceleration
    )


def nominal_g(p: ModelParams, u: float, load_pressure: float) -> float:
    """g(u) of eq. 3: c k_t sqrt(P_s - sign(u) P_L).

    The square root's argument is kept at >= 1 % of P_s so that 1/g stays
    finite when the load pressure nears the supply pressure.
    """
    arg = p.supply_pressure_pa - (load_pressure if u >= 0.0 else -load_pressure)
    return p.c_h * p.valve_gain_m3_s_v_sqrt_pa * math.sqrt(max(arg, 0.01 * p.supply_pressure_pa))
