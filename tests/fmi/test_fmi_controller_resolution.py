"""The controller FMU's data resolution for an identifier built without ``resolution=``.

Such an identifier takes its resolution from each run; the export is no run, so it takes the
tolerances a run of the case would use: the case's solver, or the simulator's defaults.
"""

from __future__ import annotations

import dataclasses
import types

import balsi
from balsi.fmi.controller_config import config_from_case
from balsi.hybrid import SimulationOptions
from balsi.identify import BaLSIIdentifier, Resolution


def _direct(case, **kw) -> BaLSIIdentifier:
    """The case's identifier again, built in Python without the scenario's resolution."""
    idc = case.estimator_block
    return BaLSIIdentifier(idc.regression, idc.theta0, unknown=list(idc.unknown), parameter_set=idc.parameter_set,
                           update=idc.update_law, trigger=idc.rule, period=idc.period, name=idc.name, **kw)


def test_an_identifier_without_resolution_exports_the_cases_tolerances() -> None:
    case = balsi.load_scenario("pendulum").replace("simulation.rtol", 1e-7).replace("simulation.atol", 1e-10).build()
    scenario_cfg = config_from_case(case)
    assert (scenario_cfg.data_rtol, scenario_cfg.data_atol) == (1e-7, 1e-10)
    ident = _direct(case)
    direct = dataclasses.replace(case, estimator_block=ident)
    cfg = config_from_case(direct)
    assert (cfg.data_rtol, cfg.data_atol) == (1e-7, 1e-10)
    # a run at other tolerances changes the identifier's resolution, not the export
    loop = dataclasses.replace(direct, system=balsi.core.connect_by_name(
        [case.plant_block, case.reference_block, case.controller_block, ident], list(case.system.output_labels)))
    balsi.simulate(loop, horizon=0.5, t_eval=[0.0, 0.5], rtol=1e-5, atol=1e-7)
    assert ident.resolution == Resolution(rtol=1e-5, atol=1e-7)
    assert (config_from_case(direct).data_rtol, config_from_case(direct).data_atol) == (1e-7, 1e-10)


def test_without_a_solver_the_simulators_defaults_apply_and_a_given_resolution_wins() -> None:
    case = balsi.load_scenario("pendulum").build()
    fields = {f.name: getattr(case, f.name) for f in dataclasses.fields(case) if f.name != "solver"}
    bare = types.SimpleNamespace(**fields | {"estimator_block": _direct(case)})
    cfg = config_from_case(bare)
    defaults = SimulationOptions()
    assert (cfg.data_rtol, cfg.data_atol) == (defaults.rtol, defaults.atol)
    exact = dataclasses.replace(case, estimator_block=_direct(case, resolution=Resolution()))
    assert (config_from_case(exact).data_rtol, config_from_case(exact).data_atol) == (0.0, 0.0)
