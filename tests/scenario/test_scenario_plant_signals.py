"""[plant] signals on a factory's block, and the keys' TOML form (the FMU side: tests/fmi/test_fmi_drive.py)."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

import balsi
from balsi.core.errors import ScenarioError
from balsi.scenario import Scenario, load_scenario

FACTORY = textwrap.dedent("""
    from balsi.models import Pendulum

    def make(m=1.0):
        block = Pendulum(m=m).plant(name="plant")  # a pendulum whose signals a tool named
        block.set_inputs(["F"])
        block.set_outputs(["angle", "rate"])
        return block
""")


def _scenario(tmp_path, signals: str | None) -> Scenario:
    (tmp_path / "foreign.py").write_text(FACTORY)
    line = f"signals = {signals}\n" if signals else ""
    text = (f'name = "foreign"\n[plant]\nfactory = "foreign.py:make"\nm = 2.0\n{line}'
            '[model]\nmodel = "pendulum"\nm = 2.0\n'
            "[reference]\nq_des = [1.5707963267948966]\n[initial]\nq = [0.2]\n"
            "[identifier]\ntheta_hat0 = { J = 0.3, mgl = 3.0 }\nperiod = 2.0\n[simulation]\nhorizon = 6.0\n")
    return Scenario.from_toml_text(text, base_dir=tmp_path).trust()


def test_a_factory_block_with_foreign_names_is_wired_by_signals(tmp_path):
    sc = _scenario(tmp_path, '{ tau1 = "F", q1 = "angle", qd1 = "rate" }')
    assert dict(sc.plant.signals) == {"tau1": "F", "q1": "angle", "qd1": "rate"}
    assert "signals" not in sc.plant.parameters  # not passed to the factory
    assert Scenario.from_toml_text(sc.to_toml()) == sc
    case = sc.build()
    assert case.plant_block.input_labels == ["tau1"] and case.plant_block.output_labels == ["q1", "qd1"]
    res = balsi.simulate(case)
    # The block is a pendulum of m = 2, lc = 0.5, I = 0.25: J = I + m lc² = 0.75, mgl = 2 · 9.81 · 0.5.
    est = [res.output("J_hat")[-1], res.output("mgl_hat")[-1]]
    np.testing.assert_allclose(est, [0.25 + 2.0 * 0.25, 2.0 * 9.81 * 0.5], rtol=1e-6)


def test_a_factory_block_without_the_map_says_how_to_map_it(tmp_path):
    with pytest.raises(ScenarioError, match=r"^plant: the plant block lacks the model's signals \['q1', 'qd1', "
                       r"'tau1'\] \(its inputs are \['F'\], its outputs \['angle', 'rate'\]\); map them with "
                       r"plant.signals"):
        _scenario(tmp_path, None).build()


def test_a_factory_map_to_a_missing_signal_lists_the_blocks_outputs(tmp_path):
    with pytest.raises(ScenarioError, match=r"^plant.signals.q1: expected an output of the block 'plant' "
                       r'\(angle, rate\), got "theta"$'):
        _scenario(tmp_path, '{ tau1 = "F", q1 = "theta", qd1 = "rate" }').build()


def test_signals_apply_to_fmu_and_factory_plants_only():
    sc = load_scenario("pendulum")
    with pytest.raises(ScenarioError, match="^plant.signals: unknown key"):
        sc.replace("plant.signals", {"tau1": "F"})
    with pytest.raises(ScenarioError, match="^plant.validate: unknown key"):
        sc.replace("plant.validate", False)


@pytest.mark.parametrize("signals, message", [
    ({"tau1": 3}, r'^plant.signals.tau1: expected the name of a plant variable \(a non-empty string\), got 3$'),
    ({"tau1": ""}, r'^plant.signals.tau1: expected the name of a plant variable'),
    ({"tau-1": "F"}, r'^plant.signals.tau-1: expected a balsi signal name'),
    ("F", r'^plant.signals: expected a table, got "F"$'),
])
def test_malformed_maps_are_refused_when_read(signals, message):
    sc = load_scenario("paper-fmu")
    with pytest.raises(ScenarioError, match=message):
        sc.replace("plant.signals", signals)
