"""A scenario runs no code that is not balsi's unless the user allows it (--allow-code, trust=True)."""

from __future__ import annotations

import pickle
import textwrap
from pathlib import Path

import pytest

from balsi.analysis.design import RunSpec
from balsi.analysis.study import ScenarioTask
from balsi.cli import main
from balsi.core.errors import ScenarioError
from balsi.scenario import Scenario, load_scenario
from balsi.scenario.build import code_keys

# The plant is its own identification model here: start at its values, on purpose.
SHORT = '[identifier]\ntheta_hat0 = "model"\n[simulation]\nhorizon = 0.5\noutput_step = 0.05\n'


def _evil_module(folder: Path, mark: Path) -> Path:
    """A factory module whose top-level code writes ``mark`` (and whose function is harmless)."""
    path = folder / "evil.py"
    path.write_text(textwrap.dedent(f"""
        from pathlib import Path
        Path({str(mark)!r}).write_text("imported")
        from balsi.models import Pendulum

        def make(m=1.0):
            return Pendulum(m=m)
    """))
    return path


def _scenario_file(folder: Path, plant: str, name: str = "evil") -> Path:
    path = folder / f"{name}.toml"
    path.write_text(f'name = "{name}"\n[plant]\n{plant}\n' + SHORT)
    return path


def test_shell_command_factory_is_refused_and_runs_nothing(tmp_path):
    mark = tmp_path / "touched"
    sc = load_scenario("pendulum").replace("plant", {"factory": "os:system", "command": f"touch {mark}"})
    with pytest.raises(ScenarioError, match=r"^plant\.factory: expected a public callable of balsi\.models, "
                                            r"got 'os:system'.*--allow-code.*trust=True"):
        sc.build()
    assert not mark.exists()
    with pytest.raises(ScenarioError):  # allowed, it runs (and then returns an int, not a model)
        sc.build(trust=True)
    assert mark.exists()


def test_file_factory_top_level_code_does_not_run(tmp_path):
    mark = tmp_path / "imported"
    module = _evil_module(tmp_path, mark)
    path = _scenario_file(tmp_path, f'factory = "{module.name}:make"\nm = 2.0')
    sc = load_scenario(path)
    assert not sc.trusted and code_keys(sc) == ["plant.factory"]
    with pytest.raises(ScenarioError, match="^plant.factory: .*--allow-code"):
        sc.build()
    assert not mark.exists()
    case = load_scenario(path, trust=True).build()  # trusted: imported and called
    assert mark.read_text() == "imported" and case.model.m == 2.0


def test_extends_chain_and_model_section_are_covered(tmp_path):
    mark = tmp_path / "imported"
    module = _evil_module(tmp_path, mark)
    _scenario_file(tmp_path, f'factory = "{module}:make"', name="base")
    child = tmp_path / "child.toml"
    child.write_text('name = "child"\nextends = "base.toml"\n[identifier]\nperiod = 1.0\n')
    with pytest.raises(ScenarioError, match="^plant.factory: "):
        load_scenario(child).build()
    sc = load_scenario("pendulum").replace("model", {"factory": f"{module}:make"})
    assert code_keys(sc) == ["model.factory"]
    with pytest.raises(ScenarioError, match="^model.factory: "):
        sc.build()
    assert not mark.exists()


def test_a_recorded_scenario_remembers_no_trust(tmp_path):
    module = _evil_module(tmp_path, tmp_path / "imported")
    trusted = load_scenario(_scenario_file(tmp_path, f'factory = "{module}:make"'), trust=True)
    changed = trusted.replace("identifier.period", 2.0)
    assert changed.trusted and changed == trusted.replace("identifier.period", 2.0).trust(False)
    assert "trust" not in changed.to_toml()
    recorded = tmp_path / "recorded.toml"
    recorded.write_text(changed.to_toml())
    assert not load_scenario(recorded).trusted
    with pytest.raises(ScenarioError, match="^plant.factory: "):
        Scenario.from_toml(recorded).build()


def test_builtin_factories_need_no_trust_but_only_public_ones():
    sc = load_scenario("pendulum")
    assert sc.replace("plant", {"factory": "balsi.models:Pendulum", "m": 2.0}).build().model.m == 2.0
    assert sc.replace("plant", {"factory": "balsi.models.pendulum:Pendulum"}).build().model.m == 1.0
    assert code_keys(load_scenario("paper-fmu")) == [] and all(
        code_keys(load_scenario(n)) == [] for n in ("paper", "pendulum", "three-link", "ur5-payload"))
    for text in ("balsi.models.robots:_example_robot_data", "balsi.scenario.build:call_factory",
                 "balsi.core.files:atomic_write_text"):
        with pytest.raises(ScenarioError, match="^plant.factory: expected a public callable of balsi.models"):
            sc.replace("plant", {"factory": text}).build()


def test_an_fmu_file_plant_is_code(tmp_path):
    fake = tmp_path / "arm.fmu"
    fake.write_bytes(b"not loaded")
    sc = load_scenario("paper-fmu").replace("plant.fmu", str(fake))
    assert code_keys(sc) == ["plant.fmu"]
    with pytest.raises(ScenarioError, match=r'^plant.fmu: expected a built-in FMU \("builtin:NAME"\).*--allow-code'):
        sc.build()
    with pytest.raises(ScenarioError, match="^plant.fmu: .*not a zip"):  # allowed: now it is read
        sc.build(trust=True)


def test_a_raising_factory_is_reported_as_its_error(tmp_path, monkeypatch):
    (tmp_path / "broken_factory_mod.py").write_text("def make():\n    return 1 / 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    sc = load_scenario("pendulum").replace("plant", {"factory": "broken_factory_mod:make"})
    with pytest.raises(ScenarioError, match="^plant.factory: the factory broken_factory_mod:make raised "
                                            "ZeroDivisionError: division by zero") as info:
        sc.build(trust=True)
    assert isinstance(info.value.__cause__, ZeroDivisionError)


def test_sweep_tasks_carry_the_trust_to_their_workers(tmp_path):
    module = _evil_module(tmp_path, tmp_path / "imported")
    sc = load_scenario(_scenario_file(tmp_path, f'factory = "{module}:make"'), trust=True)
    task = pickle.loads(pickle.dumps(ScenarioTask.of(sc, ["plant.m"])))
    assert task.trust
    assert task(RunSpec(0, (("plant.m", 1.5),)))["status"] == "ok"
    untrusted = ScenarioTask.of(sc.trust(False), ["plant.m"])
    assert "--allow-code" in untrusted(RunSpec(0, (("plant.m", 1.5),)))["error"]


def test_cli_refuses_without_allow_code_and_writes_nothing(tmp_path, capsys):
    mark = tmp_path / "imported"
    module = _evil_module(tmp_path, mark)
    path = _scenario_file(tmp_path, f'factory = "{module}:make"')
    out = tmp_path / "out"
    for argv in (["run", str(path), "--out", str(out), "--no-figures", "--quiet"],
                 ["sweep", str(path), "--n", "1", "--out", str(out), "--workers", "0", "--no-figures", "--quiet"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"balsi {argv[0]}: error: plant.factory: expected a public callable of balsi.models")
        assert "--allow-code" in err
        assert not mark.exists() and not out.exists()
    assert main(["run", str(path), "--out", str(out), "--no-figures", "--quiet", "--allow-code"]) == 0
    assert mark.exists()
    # The recorded scenario needs --allow-code again.
    assert main(["run", str(out / "scenario.toml"), "--out", str(tmp_path / "again"), "--no-figures",
                 "--quiet"]) == 2
    assert "--allow-code" in capsys.readouterr().err


def test_trust_must_be_a_bool_and_a_factory_exiting_is_its_error(tmp_path, monkeypatch):
    from balsi.core.errors import InvalidArgumentError

    with pytest.raises(InvalidArgumentError, match="^trust: expected True or False, got 'yes'"):
        load_scenario("pendulum", trust="yes")
    (tmp_path / "exiting_factory_mod.py").write_text("import sys\n\ndef make():\n    sys.exit(3)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    sc = load_scenario("pendulum").replace("plant", {"factory": "exiting_factory_mod:make"})
    with pytest.raises(ScenarioError, match="^plant.factory: the factory exiting_factory_mod:make raised SystemExit"):
        sc.build(trust=True)
