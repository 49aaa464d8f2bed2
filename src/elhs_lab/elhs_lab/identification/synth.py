"""Bags recorded from the offline simulator, for testing and benchmarking the identification
without ROS (:func:`elhs_lab.bags.simbag.write_offline_bag`: ``state`` and ``command``).

:data:`CHANGED_PLANT` is the plant of the figures of merit (docs/identification.md): the
bench preset with the flow gain x0.8, the bulk modulus x0.7, the valve at 35 Hz and the
friction (viscous, Coulomb, static) x2, none of which the fit is told.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from elhs_core.params import SuiteParams, from_mapping
from elhs_lab.bags.simbag import write_offline_bag

__all__ = ["CHANGED_PLANT", "EXCITATION", "NOISELESS", "excitation_params", "write_sim_bag"]

CHANGED_PLANT: dict[str, Any] = {
    "plant.valve_gain_scale": 0.8,
    "plant.bulk_modulus_scale": 0.7,
    "plant.spool_natural_frequency_hz": 35.0,
    "model.viscous_damping_n_s_m": 900.0,
    "plant.coulomb_friction_n": 60.0,
    "plant.static_friction_n": 100.0,
}
# the identification run: the low-gain PID on the excitation over 1-19 mm
EXCITATION: dict[str, Any] = {
    "controller.name": "pid",
    "trajectory.name": "excitation",
    "trajectory.amplitude_m": 0.018,
    "trajectory.offset_m": 0.001,
}
NOISELESS: dict[str, Any] = {
    "plant.position_noise_m": 0.0,
    "plant.pressure_noise_pa": 0.0,
    "plant.adc_bits": 0,
}


def excitation_params(
    duration_s: float, plant: Mapping[str, Any] | None = None, noise: bool = True, seed: int = 1
) -> SuiteParams:
    """The bench preset on the excitation, with ``plant`` changes, with or without the
    sensors' noise and ADC."""
    mapping: dict[str, Any] = {"preset": "bench", **EXCITATION, "loop.duration_s": duration_s}
    mapping.update(plant or {})
    mapping["plant.noise_seed"] = seed
    if not noise:
        mapping.update(NOISELESS)
    return from_mapping(mapping)


def write_sim_bag(bag_dir: Path, params: SuiteParams) -> Path:
    """Run ``params`` offline and write its ``state`` and ``command`` as a bag."""
    return write_offline_bag(bag_dir, params, ("state", "command"), "offline-simulation")
