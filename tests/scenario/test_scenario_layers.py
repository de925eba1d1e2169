"""The scenario's two layers: the data (``ScenarioSpec``) that validate and build take, and the
``Scenario`` users handle, which adds the operations. Whatever makes a scenario hands back a
``Scenario``; the lower functions keep the class they are given."""

import copy
import dataclasses
import hashlib
import pickle
import subprocess
import sys

import pytest

from balsi.core.errors import InvalidArgumentError
from balsi.scenario import IdentifierSpec, PlantSpec, Scenario, ScenarioSpec, build_case, load_scenario
from balsi.scenario.registry import builtin_path
from balsi.scenario.validate import doc_from_scenario, replace_keys, scenario_digest, scenario_from_doc


def _ways_to_make(sc: Scenario, tmp_path) -> dict[str, object]:
    path = tmp_path / "sc.toml"
    path.write_text(sc.to_toml(), encoding="utf-8")
    return {
        "load_scenario(name)": load_scenario("pendulum"),
        "load_scenario(path)": load_scenario(path),
        "from_toml": Scenario.from_toml(builtin_path("pendulum")),
        "from_toml_text": Scenario.from_toml_text(sc.to_toml()),
        "replace": sc.replace("identifier.period", 2.0),
        "trust": sc.trust(),
        "pickle": pickle.loads(pickle.dumps(sc)),
        "copy": copy.copy(sc),
        "deepcopy": copy.deepcopy(sc),
        "dataclasses.replace": dataclasses.replace(sc, name="other"),
        "in Python": Scenario(name="p", plant=PlantSpec(model="pendulum")),
    }


def test_every_way_of_making_a_scenario_gives_the_class_with_the_operations(tmp_path):
    sc = load_scenario("pendulum")
    made = _ways_to_make(sc, tmp_path)
    wrong = {how: type(x).__name__ for how, x in made.items() if type(x) is not Scenario}
    assert not wrong, wrong
    assert sc.build().scenario is sc
    assert repr(sc).startswith("Scenario(name='pendulum', plant=PlantSpec(model='pendulum'")


def test_the_digest_is_the_sha256_of_the_toml_text():
    sc = load_scenario("paper").replace("controller.alpha", 3.0)
    expected = hashlib.sha256(sc.to_toml().encode("utf-8")).hexdigest()
    assert sc.digest == expected == scenario_digest(sc)
    assert load_scenario("paper").digest != expected


def test_the_lower_functions_keep_the_class_they_are_given():
    doc = {"name": "p", "plant": {"model": "pendulum", "m": 2}}
    data = scenario_from_doc(doc)
    assert type(data) is ScenarioSpec and not hasattr(data, "build")
    full = scenario_from_doc(doc, None, Scenario)
    assert type(full) is Scenario
    assert type(replace_keys(data, {"plant.m": 3.0})) is ScenarioSpec
    assert type(replace_keys(full, {"plant.m": 3.0})) is Scenario
    # Equality is a dataclass's: same class and values. The data is not the scenario...
    assert data != full and doc_from_scenario(data) == full.to_doc()
    # ...and becomes one field for field.
    assert Scenario(**{f.name: getattr(data, f.name) for f in dataclasses.fields(data)}) == full
    # The data's own check runs for both (a built-in model's parameters are filled in).
    assert dict(data.plant.parameters) == {"m": 2.0, "lc": 0.5, "I": 0.25, "g": 9.81}
    for bad in (dict, "Scenario", None):
        with pytest.raises(InvalidArgumentError, match=r"^cls: expected ScenarioSpec or a subclass of it, got "):
            scenario_from_doc(doc, None, bad)  # type: ignore[arg-type]


def test_the_build_takes_the_data():
    data = ScenarioSpec(name="p", plant=PlantSpec(model="pendulum"), identifier=IdentifierSpec(theta_hat0="model"))
    case = build_case(data, identify=False)
    assert case.scenario is data
    # The pendulum's θ = (J, mgl) with J = I + m lc², from its default parameters.
    assert case.theta_names == ("J", "mgl")
    assert case.theta_hat0.tolist() == pytest.approx([0.25 + 1.0 * 0.5**2, 1.0 * 9.81 * 0.5], rel=1e-15)


def test_trust_keeps_the_class_and_refuses_a_non_boolean():
    data = ScenarioSpec(name="p", plant=PlantSpec(model="pendulum"))
    assert type(data.trust()) is ScenarioSpec and data.trust().trusted and not data.trusted
    sc = load_scenario("pendulum")
    assert sc.replace("plant.m", 2.0).trusted is False and sc.trust().replace("plant.m", 2.0).trusted is True
    with pytest.raises(ValueError, match=r"^trust: expected True or False, got 'yes'$"):
        sc.trust("yes")  # type: ignore[arg-type]


def test_a_scenario_pickled_here_is_the_same_scenario_in_a_fresh_interpreter():
    """What a process-pool or Dask worker does: unpickle in another interpreter, compare there."""
    sc = load_scenario("paper").replace({"identifier.period": 3.0, "plant.me": 2.5})
    child = (
        "import pickle, sys\n"
        "sc = pickle.loads(sys.stdin.buffer.read())\n"
        "print(type(sc).__module__, type(sc).__qualname__)\n"
        "print(sc.digest)\n"
        "print(sc.get('plant.me'), sc.get('identifier.period'))\n"
    )
    out = subprocess.run([sys.executable, "-c", child], input=pickle.dumps(sc), capture_output=True,
                         check=True, timeout=120).stdout.decode().splitlines()
    assert out == ["balsi.scenario.scenario Scenario", hashlib.sha256(sc.to_toml().encode()).hexdigest(),
                   "2.5 3.0"]
