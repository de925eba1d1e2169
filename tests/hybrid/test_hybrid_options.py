"""SimulationOptions: one typed, validated, serialisable home of simulate's settings."""

from __future__ import annotations

import json
import math

import control as ct
import numpy as np
import pytest

import balsi
from balsi.core import InvalidArgumentError, ScenarioError
from balsi.hybrid import SimulationOptions
from balsi.scenario import load_scenario


def _lag():  # type: ignore[no-untyped-def]
    return ct.nlsys(lambda t, x, u, p: -x, None, states=["x"], outputs=["x"], inputs=0, name="lag")


def test_defaults_are_the_documented_ones():
    opts = SimulationOptions()
    assert (opts.method, opts.rtol, opts.atol, opts.max_step, opts.first_step, opts.backend) == (
        "DOP853", 1e-9, 1e-11, math.inf, None, "python")
    assert (opts.max_state, opts.max_events_per_instant, opts.max_window_events, opts.event_window) == (
        1e10, 100, 1000, None)
    assert (opts.min_step_ratio, opts.max_small_steps, opts.wall_time) == (1e-5, 500, math.inf)
    # the docstring of simulate states the same step floor default
    assert "(default 1e-5)" in balsi.simulate.__doc__


def test_round_trip_through_json_and_mapping_view():
    opts = SimulationOptions(method="Radau", atol=[1e-8, 1e-9], max_step=0.1, event_window=0.5, backend="auto")
    text = json.dumps(opts.to_dict())
    back = SimulationOptions.from_dict(json.loads(text))
    assert back == opts and hash(back) == hash(opts)
    assert back.atol == (1e-8, 1e-9) and opts["method"] == "Radau" and dict(opts)["max_step"] == 0.1
    assert opts.replace(rtol=1e-6).rtol == 1e-6 and opts.replace(rtol=None) is opts
    with pytest.raises(TypeError, match="rtoll"):
        opts.replace(rtoll=1.0)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"method": "Euler"}, "method must be one of"),
        ({"backend": "gpu"}, "backend must be one of"),
        ({"rtol": 0.0}, "rtol must be positive and finite"),
        ({"atol": [1e-9, -1.0]}, "atol must be positive and finite"),
        ({"max_events_per_instant": 2.5}, "max_events_per_instant must be a positive int"),
        ({"max_window_events": True}, "max_window_events must be a positive int"),
        ({"min_step_ratio": -1.0}, "min_step_ratio must be a finite number >= 0"),
        ({"wall_time": "long"}, "wall_time must be a positive number"),
    ],
)
def test_bad_values_are_refused_by_name(changes, match):
    with pytest.raises(InvalidArgumentError, match=match):
        SimulationOptions(**changes)
    with pytest.raises(InvalidArgumentError, match=match):
        SimulationOptions().replace(**changes)


def test_unknown_keys_and_keywords_are_refused():
    with pytest.raises(InvalidArgumentError, match=r"unknown option\(s\) \['rtoll'\]"):
        SimulationOptions.from_dict({"rtoll": 1e-6})
    with pytest.raises(TypeError, match="rtoll"):
        balsi.simulate(_lag(), [1.0], 1.0, rtoll=1e-6)


def test_keywords_override_the_options_object():
    # max_step bounds the steps: 1 s at 0.01 takes at least 100 steps, at 0.25 at least 4.
    fine = SimulationOptions(max_step=0.01)
    res = balsi.simulate(_lag(), [1.0], 1.0, options=fine)
    assert res.stats["n_steps"] >= 100
    res = balsi.simulate(_lag(), [1.0], 1.0, options=fine, max_step=0.25, rtol=1e-3, atol=1e-6)
    assert 4 <= res.stats["n_steps"] < 100
    # either way the lag decays as exp(-t) (the independent check)
    assert res.x[0, -1] == pytest.approx(math.exp(-1.0), rel=1e-3)


def test_a_case_solver_is_an_options_object_and_options_replace_it():
    case = load_scenario("pendulum").replace({"simulation.horizon": 0.5, "simulation.max_step": 0.01}).build()
    assert isinstance(case.solver, SimulationOptions) and case.solver.max_step == 0.01
    res = balsi.simulate(case)
    assert res.stats["n_steps"] >= 50
    coarse = balsi.simulate(case, options=case.solver.replace(max_step=0.25))
    assert coarse.stats["n_steps"] < res.stats["n_steps"]
    np.testing.assert_allclose(coarse.x[:, -1], res.x[:, -1], rtol=1e-6, atol=1e-8)


def test_the_scenario_section_reads_the_options_checks():
    sc = load_scenario("pendulum")
    assert sc.simulation.options() == SimulationOptions(
        method=sc.simulation.method, rtol=sc.simulation.rtol, atol=sc.simulation.atol, max_step=sc.simulation.max_step)
    with pytest.raises(ScenarioError, match="simulation.method"):
        sc.replace("simulation.method", "Euler")
    with pytest.raises(ScenarioError, match="simulation.rtol"):
        sc.replace("simulation.rtol", -1.0)
