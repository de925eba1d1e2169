"""Bad scenario input in Python and in files: every key of every kind of scenario with a wrong
value, TOML files that extend a built-in with one, and files that are broken as files.

Each must raise a :class:`ScenarioError` (a ``ValueError``) whose message starts with the
dotted key (or the file) and says what was expected; nothing is written anywhere.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from balsi.core.errors import ScenarioError
from balsi.scenario import load_scenario

# (scenario, key, value, the message's start); the key is changed with Scenario.replace and built
REPLACE_CASES = [
    ("paper", "simulation.horizon", -1.0, "simulation.horizon: expected a positive number, got -1.0"),
    ("paper", "simulation.horizon", math.nan, "simulation.horizon: expected a positive number (finite), got nan"),
    ("paper", "simulation.horizon", "10", 'simulation.horizon: expected a positive number, got "10"'),
    ("paper", "simulation.horizon", True, "simulation.horizon: expected a positive number, got true"),
    ("paper", "simulation.horizon", [1.0], "simulation.horizon: expected a positive number, got [1.0]"),
    ("paper", "simulation.horizon", None, "simulation.horizon: expected a positive number, got None"),
    ("paper", "simulation.horizon", 1j, "simulation.horizon: expected a positive number, got 1j"),
    ("paper", "simulation.rtol", 1.0, "simulation.rtol: rtol must be below 1"),
    ("paper", "simulation.rtol", math.inf, "simulation.rtol: expected a positive number (finite), got inf"),
    ("paper", "simulation.atol", -0.0, "simulation.atol: expected a positive number, got -0.0"),
    ("paper", "simulation.max_step", -math.inf, "simulation.max_step: expected a positive number, got -inf"),
    ("paper", "simulation.backend", 3, "simulation.backend: expected one of"),
    ("paper", "identifier.period", 0, 'identifier.period: expected a positive number or "none", got 0'),
    ("paper", "identifier.period", "None", 'identifier.period: expected a positive number or "none", got "None"'),
    ("paper", "identifier.period", False, 'identifier.period: expected a positive number or "none", got false'),
    ("paper", "identifier.margin", -math.inf, "identifier.margin: expected a positive number"),
    ("paper", "identifier.gamma", math.nan, "identifier.gamma: expected a positive number (finite), got nan"),
    ("paper", "identifier.unknown", ["a1", ""],
     'identifier.unknown: expected a non-empty list of names, got ["a1", ""]'),
    ("paper", "identifier.unknown", ["a1", 2], "identifier.unknown: expected a non-empty list of names"),
    ("paper", "identifier.unknown", ["c1"], "identifier.unknown: unknown name 'c1'"),
    ("paper", "identifier.theta_hat0", [1.0, 2.0],
     "identifier.theta_hat0: expected a table of initial estimates or \"model\" (start at the model's values), "
     "got [1.0, 2.0]"),
    ("paper", "identifier.theta_hat0.a1", math.inf, "identifier.theta_hat0.a1: expected a number (finite), got inf"),
    ("paper", "identifier.theta_hat0.a1", True, "identifier.theta_hat0.a1: expected a number, got true"),
    ("paper", "identifier.lyapunov", [1.0, 2.0, 3.0], "identifier.lyapunov"),
    ("paper", "identifier.lyapunov", "ab", "identifier.lyapunov"),
    ("paper", "identifier.trigger", "true", 'identifier.trigger: expected true or false, got "true"'),
    ("paper", "identifier.trigger", 0, "identifier.trigger: expected true or false, got 0"),
    ("paper", "controller.alpha", -0.5, "controller.alpha: expected a positive number, a per-joint list"),
    ("paper", "controller.alpha", [[1.0, 0.0], [0.0, math.nan]], "controller.alpha[1][1]: expected a number (finite)"),
    ("paper", "controller.alpha", [1.0, "x"], "controller.alpha: expected a positive number, a per-joint list"),
    ("paper", "controller.alpha", {"a": 1}, "controller.alpha: expected a positive number, a per-joint list"),
    ("paper", "controller.beta", [[1.0, 2.0, 3.0]], "controller.beta: expected a positive number, a per-joint list"),
    ("paper", "initial.q", [0.0, "x"], 'initial.q[1]: expected a number, got "x"'),
    ("paper", "initial.q", 0.5, "initial.q: expected a list of numbers, got 0.5"),
    ("paper", "initial.qd", [0.0, 0.0, 0.0], "initial.qd: expected 2 values (one per joint), got 3"),
    ("paper", "reference.q_des", [math.nan, 0.0], "reference.q_des[0]: expected a number (finite), got nan"),
    ("paper", "noise.angle", math.inf, "noise.angle: expected a non-negative number (finite), got inf"),
    ("paper", "noise.components", 10**12, "noise.components: expected at most 100,000 cosines per channel"),
    ("paper", "noise.components", True, "noise.components: expected an integer >= 1, got true"),
    ("paper", "noise.seed", 1.5, "noise.seed: expected an integer >= 0, got 1.5"),
    ("paper", "noise.zz", 1, "noise.zz: unknown key; expected one of angle"),
    ("paper", "plant.me", 0.0, "plant.me: must be positive, got 0.0"),
    ("paper", "plant.lc1", -1.0, "plant.lc1: must be >= 0, got -1.0"),
    ("paper", "plant.I1", "heavy", 'plant.I1: expected a number, got "heavy"'),
    ("paper", "plant.g", 1e308, "plant: expected physical parameters of a finite size"),
    ("paper", "plant.gravity_sign", True, "plant.gravity_sign: expected an integer, got true"),
    ("paper", "plant.factory", "not a factory", "plant: expected exactly one of"),
    ("paper", "model", {"model": "two_link", "zz": 1}, "model.zz: unknown key; expected one of model"),
    ("pendulum", "plant.m", 0.0, "plant.m: must be positive, got 0.0"),
    ("pendulum", "plant.I", -1.0, "plant.I: must be >= 0, got -1.0"),
    ("pendulum", "plant.lc", math.nan, "plant.lc: expected a number (finite), got nan"),
    ("pendulum", "identifier.parameter_set", "consistent", 'identifier.parameter_set: "consistent" needs a rigid-body'),
    ("pendulum", "identifier.parameter_set", "box", "identifier.bounds: missing required key"),
    ("pendulum", "identifier.bounds", 3, "identifier.bounds: expected a table, got 3"),
    ("pendulum", "identifier.bounds.J", [0.0, 1.0],
     'identifier.bounds: applies to identifier.parameter_set = "box" only'),
    ("pendulum", "reference.kind", "sinusoid", "reference.q_des: unknown key; expected one of kind, amplitude"),
    ("pendulum", "reference.duration", -1.0, "reference.duration: unknown key; expected one of kind, q_des"),
    ("pendulum", "reference", {"kind": "minimum_jerk", "q_start": [0.0], "q_end": [1.0], "duration": 0.0},
     "reference.duration: expected a positive number, got 0.0"),
    ("pendulum", "reference", {"kind": "sinusoid", "amplitude": [1.0], "frequency": [math.nan]},
     "reference.frequency[0]: expected a number (finite), got nan"),
    ("pendulum", "reference", {"kind": "sinusoid", "amplitude": [1.0]}, "reference.frequency: missing required key"),
    ("paper-fmu", "plant.interface", "xx", 'plant.interface: expected one of "me", "cs", got "xx"'),
    ("paper-fmu", "plant.step", 0.01, 'plant.step: the communication step applies to plant.interface = "cs" only'),
    ("paper-fmu", "plant.start_values", 3, "plant.start_values: expected a table, got 3"),
    ("paper-fmu", "plant.start_values.q1", "abc", 'plant.start_values.q1: expected a number or a boolean, got "abc"'),
    ("paper-fmu", "plant.theta_true", "nope", 'plant.theta_true: expected "model" or a table'),
    ("paper-fmu", "plant.fmu", "", 'plant.fmu: expected a path, got ""'),
    ("paper-fmu", "plant.fmu", 3, "plant.fmu: expected a string, got 3"),
    ("paper-fmu", "model", 3, "model: expected a table, got 3"),
    ("paper-fmu", "model.model", "nosuch", 'model.model: expected one of "two_link", "pendulum", got "nosuch"'),
    ("ur5-payload", "plant.urdf", "builtin:nosuch", "plant.urdf: name: no robot 'nosuch'"),
    ("ur5-payload", "plant.urdf", "/nonexistent.urdf", "plant.urdf: path: no URDF file at '/nonexistent.urdf'"),
    ("ur5-payload", "plant.urdf", 3, "plant.urdf: expected a string, got 3"),
    ("ur5-payload", "plant.urdf", "", 'plant.urdf: expected a path, got ""'),
    ("ur5-payload", "plant.estimate", 3, "plant.estimate: expected a non-empty list of names, got 3"),
    ("ur5-payload", "plant.payload.mass", -1.0, "plant.payload.mass: expected a positive number, got -1.0"),
    ("ur5-payload", "plant.payload.mass", math.nan, "plant.payload.mass: expected a positive number (finite)"),
    ("ur5-payload", "plant.payload.com", [0.0, 0.0], "plant.payload.com: expected 3 numbers, got [0.0, 0.0]"),
    ("ur5-payload", "plant.payload.inertia", [1.0, 2.0], "plant.payload.inertia: expected 3 diagonal values or a 3x3"),
    ("ur5-payload", "plant.payload.zz", 1, "plant.payload.zz: unknown key; expected one of link, mass"),
    ("ur5-payload", "plant.payload", 3, "plant.payload: expected a table, got 3"),
    ("ur5-payload", "plant.gravity", [0.0, 0.0], "plant.gravity: expected 3 numbers, got [0.0, 0.0]"),
    ("ur5-payload", "plant.gravity", [0.0, 0.0, math.nan], "plant.gravity[2]: expected a number (finite), got nan"),
    ("ur5-payload", "plant.locked_joints", 3, "plant.locked_joints: expected a non-empty list of names, got 3"),
    ("ur5-payload", "plant.locked_joints", ["nojoint"], "plant.urdf: locked_joints: no joint 'nojoint'"),
    ("ur5-payload", "identifier.set_margin", -1.0, "identifier.set_margin: expected a non-negative number, got -1.0"),
]


def _id(case: tuple) -> str:  # type: ignore[type-arg]
    scenario, key, value, _ = case
    return f"{scenario}:{key}={value!r}"[:80]


@pytest.mark.parametrize(("scenario", "key", "value", "shown"), REPLACE_CASES, ids=[_id(c) for c in REPLACE_CASES])
def test_a_bad_value_of_a_key_is_refused_naming_it(tmp_path, monkeypatch, scenario, key, value, shown):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError) as info:
        load_scenario(scenario).replace(key, value).build()
    assert str(info.value).startswith(shown), str(info.value)
    assert isinstance(info.value, ValueError)
    assert list(tmp_path.iterdir()) == []


# (the section and line written into a file that extends the paper scenario, the message's start)
FILE_CASES = [
    ("simulation", "horizon = -1", "simulation.horizon: expected a positive number, got -1"),
    ("simulation", "horizon = nan", "simulation.horizon: expected a positive number (finite), got nan"),
    ("simulation", 'horizon = "20"', 'simulation.horizon: expected a positive number, got "20"'),
    ("simulation", "horizon = 1979-05-27", "simulation.horizon: expected a positive number"),
    ("simulation", "horizon = { value = 3 }", "simulation.horizon: expected a positive number"),
    ("simulation", "rtol = 1.5", "simulation.rtol: rtol must be below 1"),
    ("simulation", "output_step = 50", "simulation.output_step: expected at most simulation.horizon"),
    ("identifier", "period = 0", 'identifier.period: expected a positive number or "none", got 0'),
    ("identifier", 'period = "None"', 'identifier.period: expected a positive number or "none", got "None"'),
    ("identifier", "trigger = 1", "identifier.trigger: expected true or false, got 1"),
    ("identifier", 'unknown = ["a1", "a1"]', "identifier.unknown: expected names without repeats"),
    ("identifier", "theta_hat0 = { a1 = inf }", "identifier.theta_hat0.a1: expected a number (finite), got inf"),
    ("controller", "alpha = [[1, 2], [3, -4]]", "controller.alpha must be positive definite"),
    ("controller", "alpha = 0", "controller.alpha: expected a positive number, a per-joint list"),
    ("initial", "q = [0]", "initial.q: expected 2 values (one per joint), got 1"),
    ("noise", "components = 123456789", "noise.components: expected at most 100,000 cosines per channel"),
    ("noise", "seed = -3", "noise.seed: expected an integer >= 0, got -3"),
    ("plant", "m1 = 0", "plant.m1: must be positive, got 0.0"),
    ("plant", "zz = 1", "plant.zz: unknown key; expected one of model"),
    ("reference", 'kind = "spiral"', 'reference.kind: expected one of "constant", "sinusoid", "minimum_jerk"'),
]


@pytest.mark.parametrize(("section", "line", "shown"), FILE_CASES, ids=[f"[{s}] {line}" for s, line, _ in FILE_CASES])
def test_a_bad_value_in_a_file_is_refused_naming_its_key(tmp_path, section, line, shown):
    path = tmp_path / "mine.toml"
    path.write_text(f'name = "mine"\nextends = "paper"\n\n[{section}]\n{line}\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(path).build()
    assert str(info.value).startswith(shown), str(info.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.toml"]


def _files(tmp: Path) -> dict[str, tuple[Path, str]]:
    """Files broken as files, each with the start of its message."""
    (tmp / "loop_a.toml").write_text('name = "a"\nextends = "loop_b.toml"\n')
    (tmp / "loop_b.toml").write_text('name = "b"\nextends = "loop_a.toml"\n')
    (tmp / "afolder").mkdir()
    os.symlink(tmp / "afolder", tmp / "folder_link.toml")
    os.symlink(tmp / "self_link.toml", tmp / "self_link.toml")
    cases = {
        "duplicate key": ('name = "x"\nname = "y"\n', "not valid TOML"),
        "array of tables": ('name = "x"\n[[plant]]\nmodel = "two_link"\n', "plant: expected a table"),
        "not UTF-8": (b'name = "\xff\xfe"\n', "mine.toml"),
        "NUL bytes": (b"\x00\x01\x02", "mine.toml"),
        "deep nesting": ('name = "x"\nv = ' + "[" * 40 + "]" * 40 + "\n",
                         "expected tables and arrays nested at most 16"),
        "extends a missing file": ('name = "x"\nextends = "nowhere.toml"\n',
                                   "extends: expected a built-in scenario name or an existing .toml file"),
        "extends an unknown name": ('name = "x"\nextends = "nosuch"\n', "scenario: no built-in scenario 'nosuch'"),
        "extends a number": ('name = "x"\nextends = 3\n', "extends: expected a string, got 3"),
        "extends a folder": ('name = "x"\nextends = "afolder/"\n', "extends: expected a built-in scenario name"),
        "extends in a cycle": ('name = "x"\nextends = "loop_a.toml"\n', "extends: more than 8 levels of extends"),
        "no name": ('[plant]\nmodel = "pendulum"\n', "name: missing required key"),
        "name of a number": ('name = 3\n[plant]\nmodel = "pendulum"\n', "name: expected a string, got 3"),
        "unknown section": ('name = "x"\n[plant]\nmodel = "pendulum"\n[gains]\nalpha = 1\n', "gains: unknown key"),
        "a section of a number": ('name = "x"\nplant = 3\n', "plant: expected a table, got 3"),
    }
    out = {}
    for label, (content, shown) in cases.items():
        path = tmp / f"{label.replace(' ', '_')}.toml"
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
        out[label] = (path, shown if shown != "mine.toml" else path.name)
    out["a link to a folder"] = (tmp / "folder_link.toml", "scenario: expected a .toml file, got the folder")
    out["a link to itself"] = (tmp / "self_link.toml", "scenario: no such file")
    out["a folder named .toml"] = (tmp / "afolder", "scenario: expected a .toml file, got the folder")
    return out


FILE_FAULTS = ["duplicate key", "array of tables", "not UTF-8", "NUL bytes", "deep nesting", "extends a missing file",
               "extends an unknown name", "extends a number", "extends a folder", "extends in a cycle", "no name",
               "name of a number", "unknown section", "a section of a number", "a link to a folder", "a link to itself",
               "a folder named .toml"]


@pytest.mark.parametrize("fault", FILE_FAULTS)
def test_a_broken_file_is_refused_with_what_is_wrong(tmp_path, fault):
    path, shown = _files(tmp_path)[fault]
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(ScenarioError) as info:
        load_scenario(path).build()
    assert shown in str(info.value), str(info.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.parametrize("source", [3, None, 2.5, b"paper", ["paper"]])
def test_a_scenario_argument_of_the_wrong_kind_is_refused(source):
    with pytest.raises(ScenarioError, match="scenario: expected a built-in scenario's name or a path to a .toml file"):
        load_scenario(source)


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files whatever their mode")
def test_an_unreadable_file_is_refused_naming_it(tmp_path):
    path = tmp_path / "secret.toml"
    path.write_text('name = "x"\n[plant]\nmodel = "pendulum"\n')
    path.chmod(0)
    try:
        with pytest.raises(ScenarioError, match="secret.toml"):
            load_scenario(path)
    finally:
        path.chmod(0o600)


def test_a_huge_file_is_read_as_toml_not_hung_on(tmp_path):
    # 10 000 keys of a section balsi does not know: refused by name, not after minutes
    path = tmp_path / "huge.toml"
    keys = "".join(f"k{i} = {i}\n" for i in range(10_000))
    path.write_text(f'name = "x"\n[plant]\nmodel = "pendulum"\n[junk]\n{keys}')
    with pytest.raises(ScenarioError, match="junk: unknown key"):
        load_scenario(path)
