"""The Scenario value: TOML round trips, dotted-key replace/get, and every validation error path."""

import copy
import math
import pickle
import tomllib

import pytest
from hypothesis import given
from hypothesis import strategies as st

import balsi
from balsi.core.errors import InvalidArgumentError, ScenarioError
from balsi.scenario import (
    FrozenDict,
    IdentifierSpec,
    PlantSpec,
    Scenario,
    SimulationSpec,
    builtin_scenarios,
    builtin_text,
    load_scenario,
)
from balsi.scenario.toml_io import dumps_toml, format_value, parse_value
from balsi.scenario.validate import doc_from_scenario, scenario_from_doc

BUILTINS = sorted(builtin_scenarios())


def paper_doc():
    return copy.deepcopy(tomllib.loads(builtin_text("paper")))


def test_the_builtins_are_listed_with_a_line_each():
    assert set(BUILTINS) >= {"paper", "paper-fmu", "pendulum"}
    for name, text in builtin_scenarios().items():
        assert text and "\n" not in text, name


@pytest.mark.parametrize("name", BUILTINS)
def test_toml_round_trip_is_exact_for_every_builtin(name, tmp_path):
    sc = load_scenario(name)
    text = sc.to_toml()
    again = Scenario.from_toml_text(text)
    assert again == sc and again.digest == sc.digest and again.to_toml() == text
    # Through a file too, and the file's own text (with its comments) gives the same value.
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    assert Scenario.from_toml(path) == sc == load_scenario(str(path))
    assert Scenario.from_toml_text(builtin_text(name)) == sc


def test_paper_scenario_holds_the_paper_values():
    sc = load_scenario("paper")
    assert sc.simulation.horizon == 20.0 and sc.identifier.period == 5.0
    assert sc.initial.q == (0.0, math.pi / 6) and sc.initial.qd == (-0.4, -0.1)
    assert sc.reference.q_des == (-math.pi / 2, 0.0)
    assert sc.identifier.unknown == ("a1", "a2", "a3", "a4")
    assert sc.identifier.lyapunov == (1.0, 2.5) and sc.identifier.margin == 0.8
    assert (sc.simulation.method, sc.simulation.rtol, sc.simulation.atol) == ("DOP853", 1e-9, 1e-11)
    # The paper's guess in its own parametrisation, from the TOML's base parameters.
    th = sc.identifier.theta_hat0
    a3, a4 = th["a3"], th["a4"]
    assert (th["a1"], th["a2"]) == (2.338, 0.291)
    assert a3 * a3 - a4 * a4 == pytest.approx(0.72, rel=1e-15) and a3 * a4 == pytest.approx(0.2, rel=1e-15)


def test_equality_is_by_value_and_scenarios_pickle():
    a, b = load_scenario("pendulum"), Scenario.from_toml_text(builtin_text("pendulum"))
    assert a == b and a is not b and hash(a.plant.parameters) == hash(b.plant.parameters)
    assert a != a.replace("controller.alpha", 2.0)
    assert pickle.loads(pickle.dumps(a)) == a
    assert pickle.loads(pickle.dumps(FrozenDict(x=1.0))) == {"x": 1.0}
    with pytest.raises(AttributeError):
        a.plant.parameters.x = 1  # type: ignore[attr-defined]


def test_replace_and_get_by_dotted_key():
    sc = load_scenario("paper")
    new = sc.replace("identifier.period", 3)
    assert new.identifier.period == 3.0 and sc.identifier.period == 5.0  # a new value; the old one unchanged
    assert new.get("identifier.period") == 3.0
    assert sc.replace("identifier.period", "none").get("identifier.period") is None
    many = sc.replace({"controller.alpha": [2.0, 3.0], "plant.me": 2.5, "identifier.theta_hat0.a1": 3.0})
    assert many.controller.alpha == (2.0, 3.0) and many.get("plant.me") == 2.5
    assert many.get("identifier.theta_hat0.a1") == 3.0 and many.get("identifier.theta_hat0.a2") == 0.291
    assert sc.replace("controller.beta", [[2, 0], [0, 1]]).controller.beta == ((2.0, 0.0), (0.0, 1.0))
    assert sc.get("name") == "paper" and sc.get("simulation.horizon") == 20.0
    # A whole section at once, e.g. another plant.
    other = sc.replace("plant", {"model": "two_link", "me": 3.0})
    assert other.plant.parameters["me"] == 3.0 and other.plant.parameters["m1"] == 1.0
    # The digest follows the value.
    assert sc.replace("simulation.horizon", 20).digest == sc.digest
    assert new.digest != sc.digest


@pytest.mark.parametrize(
    "key, message",
    [
        ("identifier.perod", "identifier.perod: unknown key"),
        ("plant.nope", "plant.nope: unknown key"),
        ("identifier.theta_hat0.b1", "identifier.theta_hat0.b1: unknown key (not set in this scenario)"),
        ("foo.bar", "foo.bar: unknown key"),
        ("model.m1", "model: not set in this scenario"),
    ],
)
def test_get_names_the_unknown_key(key, message):
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper").get(key)
    assert str(info.value).startswith(message)


def test_no_periodic_update_is_the_string_none_and_only_that():
    sc = load_scenario("pendulum")
    assert sc.replace("identifier.period", "none").to_doc()["identifier"]["period"] == "none"
    assert 'period = "none"' in sc.replace("identifier.period", "none").to_toml()
    for bad in (None, 0, 0.0, -1, math.nan, math.inf, "None", "off", True):
        with pytest.raises(ScenarioError) as info:
            sc.replace("identifier.period", bad)
        assert str(info.value).startswith('identifier.period: expected a positive number or "none", got ')


def test_the_message_of_the_contract():
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper").replace("identifier.period", -1)
    assert str(info.value) == 'identifier.period: expected a positive number or "none", got -1'
    assert isinstance(info.value, InvalidArgumentError) and isinstance(info.value, ValueError)


def _set(doc, dotted, value):
    *path, last = dotted.split(".")
    node = doc
    for p in path:
        node = node.setdefault(p, {})
    node[last] = value
    return doc


def _delete(doc, dotted):
    *path, last = dotted.split(".")
    node = doc
    for p in path:
        node = node[p]
    del node[last]
    return doc


VALIDATION_CASES = [
    # unknown keys
    (lambda d: _set(d, "colour", "red"), "colour: unknown key"),
    (lambda d: _set(d, "identifier.perod", 2.0), "identifier.perod: unknown key"),
    (lambda d: _set(d, "plant.m9", 1.0), "plant.m9: unknown key"),
    (lambda d: _set(d, "simulation.solver", "x"), "simulation.solver: unknown key"),
    (lambda d: _set(d, "noise.colour", "pink"), "noise.colour: unknown key"),
    (lambda d: _set(d, "reference.amplitude", [1.0, 1.0]), "reference.amplitude: unknown key"),
    # wrong types
    (lambda d: _set(d, "simulation.horizon", "20"), 'simulation.horizon: expected a positive number, got "20"'),
    (lambda d: _set(d, "simulation.rtol", True), "simulation.rtol: expected a positive number, got true"),
    (lambda d: _set(d, "controller.alpha", "big"), 'controller.alpha: expected a positive number, a per-joint list'),
    (lambda d: _set(d, "controller.alpha", [[1.0, 0.0]]), "controller.alpha: expected a positive number"),
    (lambda d: _set(d, "identifier.unknown", 3), "identifier.unknown: expected a non-empty list of names, got 3"),
    (lambda d: _set(d, "identifier.unknown", ["a1", "a1"]), "identifier.unknown: expected names without repeats"),
    (lambda d: _set(d, "identifier.trigger", 1), "identifier.trigger: expected true or false, got 1"),
    (lambda d: _set(d, "identifier.theta_hat0", {"a1": "x"}), 'identifier.theta_hat0.a1: expected a number, got "x"'),
    (lambda d: _set(d, "identifier.update", "fast"),
     'identifier.update: expected one of "exact", "relaxed", got "fast"'),
    (lambda d: _set(d, "identifier.lyapunov", [1.0]), "identifier.lyapunov: expected two positive weights"),
    (lambda d: _set(d, "initial.q", "up"), 'initial.q: expected a list of numbers, got "up"'),
    (lambda d: _set(d, "initial.q", [0.0, "x"]), 'initial.q[1]: expected a number, got "x"'),
    (lambda d: _set(d, "plant.me", "heavy"), 'plant.me: expected a number, got "heavy"'),
    (lambda d: _set(d, "plant.gravity_sign", 1.0), "plant.gravity_sign: expected an integer, got 1.0"),
    (lambda d: _set(d, "plant.model", "three_link"), 'plant.model: expected one of "two_link", "pendulum"'),
    (lambda d: _set(d, "simulation.method", "Euler"), 'simulation.method: expected one of'),
    (lambda d: _set(d, "noise.components", 0), "noise.components: expected an integer >= 1, got 0"),
    (lambda d: _set(d, "noise.angle", -1e-3), "noise.angle: expected a non-negative number, got -0.001"),
    (lambda d: _set(d, "name", "my paper"), 'name: expected letters, digits'),
    (lambda d: _set(d, "plant", 3), "plant: expected a table, got 3"),
    # periods
    (lambda d: _set(d, "identifier.period", -1), 'identifier.period: expected a positive number or "none", got -1'),
    (lambda d: _set(d, "identifier.period", math.nan),
     'identifier.period: expected a positive number or "none", got nan'),
    (lambda d: _set(d, "identifier.period", 0), 'identifier.period: expected a positive number or "none", got 0'),
    (lambda d: _set(d, "identifier.period", "never"),
     'identifier.period: expected a positive number or "none", got "never"'),
    (lambda d: _set(d, "simulation.horizon", -5.0), "simulation.horizon: expected a positive number, got -5.0"),
    (lambda d: _set(d, "simulation.output_step", 30.0), "simulation.output_step: expected at most simulation.horizon"),
    (lambda d: _set(d, "simulation.output_step", 1e-9), "simulation.output_step: 1e-09 s over 20.0 s would record"),
    # missing required
    (lambda d: _delete(d, "name"), "name: missing required key"),
    (lambda d: _delete(d, "plant"), "plant: missing required table [plant]"),
    (lambda d: _set(d, "plant", {"m1": 1.0}), "plant: missing required key, one of plant.model, plant.factory"),
    (lambda d: _set(d, "plant", {"model": "two_link", "fmu": "a.fmu"}), "plant: expected exactly one of"),
    (lambda d: _set(d, "reference", {"kind": "sinusoid", "frequency": 1.0}),
     "reference.amplitude: missing required key"),
    (lambda d: _set(d, "identifier.parameter_set", "box"), "identifier.bounds: missing required key"),
    (lambda d: _set(d, "identifier.gamma", 10.0), 'identifier.gamma: applies to identifier.update = "relaxed" only'),
    (lambda d: _set(d, "identifier.set_margin", 0.1), "identifier.set_margin: applies to"),
    # factories
    (lambda d: _set(d, "plant", {"factory": "no_colon"}), 'plant.factory: expected "package.module:function"'),
    (lambda d: _set(d, "plant", {"factory": "pkg.mod:"}), 'plant.factory: expected "package.module:function"'),
    (lambda d: _set(d, "plant", {"factory": "1pkg:make"}), 'plant.factory: expected "package.module:function"'),
    (lambda d: _set(d, "plant", {"factory": ["a:b"]}), 'plant.factory: expected a string, got ["a:b"]'),
    (lambda d: _set(d, "model", {"factory": "a b:c"}), 'model.factory: expected "package.module:function"'),
    # FMU plants
    (lambda d: _set(d, "plant", {"fmu": "arm.fmu"}), "model: required for an FMU plant (plant.fmu)"),
    (lambda d: _set(d, "plant", {"fmu": "arm.fmu", "step": 0.01}), 'plant.step: the communication step applies to'),
    (lambda d: _set(d, "plant", {"fmu": "arm.fmu", "interface": "xx"}), 'plant.interface: expected one of "me", "cs"'),
    (lambda d: _set(d, "plant", {"fmu": "arm.fmu", "interface": "cs", "step": -1}), "plant.step: expected a positive"),
    (lambda d: _set(d, "model", {"fmu": "arm.fmu"}), "model: missing required key, one of model.model"),
    (lambda d: _set(_set(d, "plant", {"fmu": "a.fmu", "theta_true": "yes"}), "model", {"model": "two_link"}),
     'plant.theta_true: expected "model" or a table'),
    (lambda d: _set(_set(d, "plant", {"fmu": "a.fmu", "theta_true": {"a1": "x"}}), "model", {"model": "two_link"}),
     'plant.theta_true.a1: expected a number, got "x"'),
    (lambda d: _set(d, "extends", "nothing-like-this"), "scenario: no built-in scenario 'nothing-like-this'"),
]


@pytest.mark.parametrize("change, message", VALIDATION_CASES)
def test_every_validation_error_starts_with_its_key_path(change, message):
    doc = change(paper_doc())
    with pytest.raises(ScenarioError) as info:
        scenario_from_doc(doc)
    assert str(info.value).startswith(message), str(info.value)


def test_replace_validates_exactly_like_toml():
    sc = load_scenario("paper")
    for key, value, message in [
        ("identifier.perod", 1.0, "identifier.perod: unknown key"),
        ("controller.alpha", -2.0, "controller.alpha: expected a positive number"),
        ("simulation.horizon", "long", 'simulation.horizon: expected a positive number, got "long"'),
        ("noise", 3, "noise: expected a table, got 3"),
        ("identifier.period.x", 1.0, "identifier.period: is a value, not a table"),
        ("", 1.0, ": expected a dotted key"),
    ]:
        with pytest.raises(ScenarioError) as info:
            sc.replace(key, value)
        assert str(info.value).startswith(message), str(info.value)


def test_build_time_errors_name_the_key():
    sc = load_scenario("paper")
    cases = [
        (sc.replace("initial.q", [0.0]), "initial.q: expected 2 values (one per joint), got 1"),
        (sc.replace("reference.q_des", [0.0, 1.0, 2.0]), "reference.q_des: expected 2 values (one per joint), got 3"),
        (sc.replace("identifier.unknown", ["a1", "c1"]), "identifier.unknown: unknown name 'c1'"),
        (sc.replace("identifier.theta_hat0.zz", 1.0), "identifier.theta_hat0.zz: unknown parameter"),
        (sc.replace({"identifier.unknown": ["a1", "a2", "a3"]}), "identifier.theta_hat0.a4: a4 is known"),
        (sc.replace("controller.alpha", [[1.0, 3.0], [-3.0, -1.0]]), "controller.alpha must be positive definite"),
        (sc.replace("controller.beta", [1.0, 2.0, 3.0]), "controller.beta as a diagonal must have length 2, got 3"),
        (sc.replace("plant.me", -1.0), "plant.me: must be positive, got -1.0"),
        (sc.replace("plant", {"factory": "no_such_module_xyz:make"}),
         "plant.factory: cannot import 'no_such_module_xyz'"),
        (sc.replace("plant", {"factory": "balsi.models:nothing"}),
         "plant.factory: 'balsi.models' has no callable 'nothing'"),
        (sc.replace("plant", {"factory": "balsi.models:Pendulum", "mass": 1.0}), "plant: the arguments do not fit"),
        (sc.replace({"plant": {"fmu": "/no/such.fmu"}, "model": {"model": "two_link"}}), "plant.fmu: no such file"),
        (sc.replace({"identifier.parameter_set": "box", "identifier.bounds": {"zz": [0, 1]}}),
         "identifier.bounds.zz: unknown parameter"),
        (load_scenario("pendulum").replace("identifier.parameter_set", "two_link_consistent"),
         'identifier.parameter_set: "two_link_consistent" needs a two-link model'),
        (sc.replace("identifier.theta_hat0.a1", -100.0).replace({"identifier.parameter_set": "two_link_consistent"}),
         "identifier: theta0 = "),
    ]
    for scenario, message in cases:
        with pytest.raises(ScenarioError) as info:
            scenario.build(trust=True)  # code allowed: the errors after that
        assert str(info.value).startswith(message), str(info.value)


def test_relative_paths_resolve_against_the_files_folder(tmp_path, monkeypatch):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "models").mkdir()
    (folder / "models" / "make.py").write_text(
        "from balsi.models import Pendulum\n\ndef pendulum(m=1.0):\n    return Pendulum(m=m)\n"
    )
    (folder / "base.toml").write_text('name = "base"\n[plant]\nmodel = "pendulum"\n[identifier]\ntheta_hat0 = "model"\n'
                                      '[simulation]\nhorizon = 3.0\n')
    (folder / "run.toml").write_text(
        'name = "mine"\nextends = "base.toml"\n'
        '[plant]\nfactory = "models/make.py:pendulum"\nm = 2.0\n'
        "[identifier]\nperiod = 1.5\n"
    )
    (folder / "fmu.toml").write_text('name = "f"\n[plant]\nfmu = "../arm.fmu"\n[model]\nmodel = "two_link"\n')
    monkeypatch.chdir(tmp_path)  # the working folder must not matter
    sc = Scenario.from_toml(folder / "run.toml")
    assert sc.plant.factory == f"{(folder / 'models' / 'make.py').resolve()}:pendulum"
    assert sc.simulation.horizon == 3.0 and sc.identifier.period == 1.5  # from the base, and its own
    assert Scenario.from_toml(folder / "fmu.toml").plant.fmu == str((tmp_path / "arm.fmu").resolve())
    case = sc.build(trust=True)
    assert case.model.m == 2.0 and case.theta_true.tolist() == pytest.approx([0.25 + 2 * 0.25, 2 * 9.81 * 0.5])
    # The resolved text is location-independent: it reads back the same from anywhere.
    elsewhere = tmp_path / "copy.toml"
    elsewhere.write_text(sc.to_toml())
    assert Scenario.from_toml(elsewhere) == sc
    # Text without a file resolves against base_dir (default: the working folder).
    text = '[plant]\nfmu = "x.fmu"\n[model]\nmodel = "pendulum"\n'
    loaded = Scenario.from_toml_text('name = "t"\n' + text, base_dir=folder)
    assert loaded.plant.fmu == str((folder / "x.fmu").resolve())
    assert Scenario.from_toml_text('name = "t"\n' + text).plant.fmu == str((tmp_path / "x.fmu").resolve())


def test_unreadable_files_and_bad_toml():
    with pytest.raises(ScenarioError, match="^scenario: no such file"):
        load_scenario("/no/such/file.toml")
    with pytest.raises(ScenarioError, match="^scenario: no built-in scenario 'papr'; expected one of paper"):
        load_scenario("papr")
    with pytest.raises(ScenarioError, match="^TOML: not valid TOML"):
        Scenario.from_toml_text("name = ")


def test_defaults_are_the_dataclass_defaults_and_written_out():
    sc = Scenario.from_toml_text('name = "minimal"\n[plant]\nmodel = "pendulum"\n')
    assert sc.identifier == IdentifierSpec() and sc.simulation == SimulationSpec()
    doc = doc_from_scenario(sc)
    assert doc["simulation"]["max_step"] == math.inf and "unknown" not in doc["identifier"]
    assert sc.plant == PlantSpec(model="pendulum", parameters=FrozenDict(m=1.0, lc=0.5, I=0.25, g=9.81))
    # Made in Python, the same scenario is equal: the model's parameters are filled in.
    assert Scenario(name="minimal", plant=PlantSpec(model="pendulum")) == sc
    # The solver's defaults have one home, the simulator's options.
    from balsi.hybrid import SimulationOptions

    keys = ("method", "rtol", "atol", "max_step")
    assert tuple(getattr(sc.simulation, k) for k in keys) == tuple(getattr(SimulationOptions(), k) for k in keys)
    assert sc.simulation.options() == SimulationOptions()


def test_canonical_writer_reads_back_every_value_type():
    doc = {
        "s": 'quote " and \\ and \n and ü', "i": -3, "f": 0.1 + 0.2, "tiny": 5e-324, "big": 1e300,
        "inf": math.inf, "ninf": -math.inf, "b": False, "l": [1.0, [2, 3], "x"], "t": {"k y": 1, "z": [True]},
        "sec": {"a": 1.5, "inline": {"p": 2.0}},
    }
    text = dumps_toml(doc)
    assert tomllib.loads(text) == doc
    assert format_value(math.nan) == "nan"
    assert parse_value('"none"') == "none" and parse_value("none") == "none" and parse_value("3") == 3
    assert parse_value("a1,a2") == ["a1", "a2"] and parse_value("[1, 2]") == [1, 2] and parse_value("true") is True


def test_balsi_reexports_the_scenario_names():
    assert balsi.Scenario is Scenario and balsi.load_scenario is load_scenario and balsi.ScenarioError is ScenarioError

_positive = st.floats(min_value=1e-300, max_value=1e300, allow_nan=False, allow_infinity=False)
_tolerance = st.floats(min_value=1e-300, max_value=0.999)  # a relative tolerance is below 1
_finite = st.floats(allow_nan=False, allow_infinity=False)


@given(
    horizon=st.floats(min_value=1e-3, max_value=1e6), rtol=_tolerance, period=st.one_of(st.just("none"), _positive),
    alpha=st.one_of(_positive, st.lists(_finite, min_size=2, max_size=2)), q=st.lists(_finite, min_size=2, max_size=2),
    a1=_finite, desc=st.text(max_size=30), seed=st.integers(min_value=0, max_value=2**62),
)
def test_round_trip_holds_for_any_valid_values(horizon, rtol, period, alpha, q, a1, desc, seed):
    sc = load_scenario("paper").replace({
        "simulation.horizon": horizon, "simulation.output_step": horizon / 10, "simulation.rtol": rtol,
        "identifier.period": period, "controller.alpha": alpha, "initial.q": q, "identifier.theta_hat0.a1": a1,
        "description": desc, "noise.seed": seed,
    })
    again = Scenario.from_toml_text(sc.to_toml())
    assert again == sc and again.digest == sc.digest
    assert again.identifier.period == (None if period == "none" else period)
