"""Builds the plant, estimator and controller of a run from :class:`SuiteParams`.

The offline runner and the ROS nodes both call these, so a parameter set means
the same thing everywhere.
"""

from __future__ import annotations

from elhs_core.controllers.asmc import AsmcLaw
from elhs_core.controllers.base import ControlLaw, Controller
from elhs_core.controllers.bceso import BcesoLaw
from elhs_core.controllers.gismc_ppc import GismcLaw
from elhs_core.controllers.gismc_ppc_paper import GismcPaperLaw
from elhs_core.controllers.pid import PidLaw
from elhs_core.estimator import Estimator
from elhs_core.model import ModelParams
from elhs_core.params import ControllerParams, SuiteParams
from elhs_core.plant import Plant
from elhs_core.ppf import PrescribedPerformance
from elhs_core.trajectories import BumplessStart, make_trajectory

__all__ = ["make_controller", "make_estimator", "make_law", "make_plant"]


def make_plant(params: SuiteParams, warm: bool = False) -> Plant:
    """The plant of ``params``; ``warm``: its compiled kernel loaded first (a throwaway
    plant stepped once), so that a real-time loop's first period is not a 50 ms one."""
    if warm:
        first = Plant(params.model, params.plant, params.loop.period_s)
        first.measure()
        first.truth()
        first.step(0.0)
    return Plant(params.model, params.plant, params.loop.period_s)


def make_estimator(params: SuiteParams) -> Estimator:
    return Estimator(params.model, params.differentiator, params.observer, params.loop.period_s)


def make_law(model: ModelParams, controller: ControllerParams, dt_s: float) -> ControlLaw:
    """The law named by ``controller.name`` with its gains."""
    name = controller.name
    if name == "pid":
        return PidLaw(controller.pid, dt_s)
    if name == "pidff":
        return PidLaw(controller.pidff, dt_s)
    if name == "asmc":
        return AsmcLaw(model, controller.asmc, dt_s)
    if name == "bceso":
        return BcesoLaw(model, controller.bceso)
    if name == "gismc_ppc":
        return GismcLaw(model, controller.gismc_ppc, dt_s)
    if name == "gismc_ppc_paper":
        return GismcPaperLaw(model, controller.gismc_ppc_paper, dt_s)
    raise AssertionError(f"controller.name {name!r} passed validation but has no law")


def make_controller(params: SuiteParams) -> Controller:
    c = params.controller
    return Controller(
        c.name,
        make_law(params.model, c, params.loop.period_s),
        BumplessStart(make_trajectory(params.trajectory), params.trajectory),
        PrescribedPerformance(params.ppf),
        c.u_max_v,
    )
