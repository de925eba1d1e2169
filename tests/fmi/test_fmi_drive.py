"""A plant FMU with a modelling tool's names (tests/fmu_sources/Drive) wired into a scenario by ``signals``.

The drive is J w' + d w = M_A + M_B with outputs phiA, wA (its states) and phiB = phiA,
wB = wA. Its own behaviour is checked against the closed-form solution of that ODE (run by
fmpy, not balsi); the loop against the FMU's parameters, which the identifier never sees.
"""

from __future__ import annotations

import textwrap
import tomllib
import warnings
import zipfile
from pathlib import Path

import control as ct
import numpy as np
import pytest

import balsi
from balsi.core.errors import FMUError, ScenarioError
from balsi.fmi import FMUImportWarning, build_fmu, load
from balsi.scenario import Scenario

DRIVE_SOURCES = Path(__file__).resolve().parents[1] / "fmu_sources" / "Drive"
DRIVE_URDF = Path(__file__).resolve().parent / "data" / "drive.urdf"
#: The FMU's parameters (its model.toml start values), the truth the identifier must find.
J, D = 0.2, 0.05
#: The guess: 2.5 and 2.4 times the truth.
GUESS = {"shaft_Izz": 0.5, "drive_fv": 0.12}
SIGNALS = '{ tau1 = "M_A", q1 = "phiA", qd1 = "wA" }'


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("drive")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a compiler warning fails the build
        return {v: build_fmu(DRIVE_SOURCES, folder, v, windows=False).path for v in ("2.0", "3.0")}


def closed_form(t: np.ndarray, torque: float, phi0: float, w0: float) -> tuple[np.ndarray, np.ndarray]:
    """phi(t), w(t) of J w' + d w = torque: w relaxes to torque/d with time constant J/d."""
    tau, w_inf = J / D, torque / D
    decay = np.exp(-t / tau)
    return phi0 + w_inf * t + (w0 - w_inf) * tau * (1.0 - decay), w_inf + (w0 - w_inf) * decay


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize("fmi_type", ["ModelExchange", "CoSimulation"])
def test_the_drive_fmu_solves_its_ode(drive, version, fmi_type):
    import fmpy

    start = {"M_A": 0.3, "M_B": 0.1, "phiA": 0.1, "wA": 0.5}
    res = fmpy.simulate_fmu(str(drive[version]), fmi_type=fmi_type, start_values=start, stop_time=3.0,
                            output=["phiA", "wA", "phiB", "wB"], output_interval=0.01,
                            relative_tolerance=1e-10 if fmi_type == "ModelExchange" else None)
    phi, w = closed_form(res["time"], 0.3 + 0.1, 0.1, 0.5)  # both flanges' torques drive the one inertia
    np.testing.assert_allclose(res["wA"], w, rtol=0, atol=1e-8)
    np.testing.assert_allclose(res["phiA"], phi, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(res["phiB"], res["phiA"])  # flange B turns with flange A
    np.testing.assert_array_equal(res["wB"], res["wA"])


def test_rename_wires_the_fmu_by_balsis_names_and_unmapped_inputs_keep_their_start(drive):
    rename = {"M_A": "tau1", "phiA": "q1", "wA": "qd1"}
    with load(drive["2.0"], "me", name="plant", rename=rename) as every:
        assert every.input_labels == ["tau1", "M_B"]  # by default every real input is a block input
    with load(drive["2.0"], "me", name="plant", rename=rename, inputs=["M_A"], start_values={"M_B": 0.1}) as plant:
        assert plant.input_labels == ["tau1"] and plant.output_labels[:2] == ["q1", "qd1"]
        assert plant.signal_map["tau1"] == "M_A"
        source = ct.nlsys(None, lambda t, x, u, p: np.array([0.3]), inputs=0, outputs=["tau1"], name="source")
        loop = ct.interconnect([plant, source], inputs=[], outputs=["q1", "qd1"], check_unused=False)
        plant.set_initial_state({"q1": 0.1, "qd1": 0.5})  # balsi's names reach the FMU's states
        res = balsi.simulate(loop, None, 3.0, t_eval=np.linspace(0.0, 3.0, 31), rtol=1e-10, atol=1e-12)
    # M_B is no block input: it keeps its start value 0.1 and adds to tau1.
    phi, w = closed_form(res.t, 0.3 + 0.1, 0.1, 0.5)
    np.testing.assert_allclose(res.output("q1"), phi, atol=1e-7)
    np.testing.assert_allclose(res.output("qd1"), w, atol=1e-7)


def drive_scenario(path: Path, folder: Path, **plant: str) -> Scenario:
    extra = "".join(f"{k} = {v}\n" for k, v in plant.items())
    text = textwrap.dedent(f"""\
        name = "drive"
        [plant]
        fmu = "{path}"
        signals = {SIGNALS}
        theta_true = "model"   # the URDF states the FMU's J and d: reports compare with them
        """) + extra + textwrap.dedent(f"""\
        [model]
        urdf = "{DRIVE_URDF}"
        [reference]
        kind = "sinusoid"
        amplitude = [0.5]
        frequency = [1.0]
        [identifier]
        theta_hat0 = {{ shaft_Izz = {GUESS['shaft_Izz']}, drive_fv = {GUESS['drive_fv']} }}
        period = 2.0
        [simulation]
        horizon = 8.0
        """)
    toml = folder / "drive.toml"
    toml.write_text(text)
    return Scenario.from_toml(toml).trust()


def _identified(case, res) -> dict[str, float]:
    return {n: float(res.output(f"{n}_hat")[-1]) for n in case.theta_names}


def _assert_tracks(res) -> None:
    """The error's last quarter is small beside its first (before the first update, at t = 2 s)."""
    e, t = np.abs(res.output("e_q1")), res.t
    first, last = e[t < 2.0].max(), e[t >= 0.75 * t[-1]].max()
    assert last < 0.01 and last < 0.05 * first, (first, last)


def test_a_scenario_wired_by_signals_identifies_the_drive_fmu(drive, tmp_path):
    sc = drive_scenario(drive["2.0"], tmp_path)
    case = sc.build()
    assert case.theta_names == ("shaft_Izz", "drive_fv") and case.plant_block.input_labels == ["tau1"]
    np.testing.assert_allclose(case.theta_hat0, [0.5, 0.12])  # 2.5x and 2.4x the FMU's J and d
    res = balsi.simulate(case)
    got = _identified(case, res)
    assert got["shaft_Izz"] == pytest.approx(J, rel=1e-4) and got["drive_fv"] == pytest.approx(D, rel=1e-4)
    _assert_tracks(res)


@pytest.fixture(scope="module")
def cs_run(drive, tmp_path_factory):
    """The co-simulation loop (FMI 3.0, h = 1e-3), simulated once for the tests below."""
    sc = drive_scenario(drive["3.0"], tmp_path_factory.mktemp("cs"), interface='"cs"', step="1e-3")
    case = sc.replace({"simulation.horizon": 6.0, "simulation.output_step": 0.05}).build()
    return case, balsi.simulate(case)


@pytest.mark.slow
def test_the_co_simulation_drive_tracks_and_identifies_to_1e_4(cs_run):
    # The identifier reads the torque the FMU held over each step and the Hermite interpolant of
    # its sampled (q, q̇), so the hold does not enter the estimate (it did: 1.9e-3 and 2.6e-3).
    case, res = cs_run
    got = _identified(case, res)
    assert got["shaft_Izz"] == pytest.approx(J, rel=1e-4) and got["drive_fv"] == pytest.approx(D, rel=1e-4)
    _assert_tracks(res)


@pytest.mark.parametrize("signals, message", [
    ('{ tau1 = "M_C", q1 = "phiA", qd1 = "wA" }',
     r'^plant.signals.tau1: expected an input of Drive-fmi2.fmu \(M_A, M_B\), got "M_C"$'),
    ('{ tau1 = "M_A", q1 = "M_B", qd1 = "wA" }',
     r'^plant.signals.q1: expected an output of Drive-fmi2.fmu \(phiA, wA, phiB, wB\), got "M_B" '
     r"\('M_B' is not an output of it\)$"),
    ('{ tau1 = "M_A", q1 = "phiA" }',
     r"^plant.signals.qd1: missing; Drive-fmi2.fmu has no output named qd1: map it to one of its outputs "
     r"\(phiA, wA, phiB, wB\)$"),
    ('{ tau1 = "M_A", q1 = "phiA", qd1 = "phiA" }',
     r'^plant.signals.qd1: "phiA" is already the plant variable of plant.signals.q1'),
    ('{ tau1 = "M_A", q1 = "phiA", qd1 = "wA", qd2 = "wB" }',
     r"^plant.signals.qd2: unknown balsi signal; expected one of tau1, q1, qd1"),
    ('{ tau1 = "M_A", q1 = "phiA", qd1 = "d" }',
     r"^plant.signals.qd1: expected an output .* got \"d\" \('d' is not an output of it\)$"),
])
def test_bad_signal_maps_name_the_key_and_list_the_fmus_variables(drive, tmp_path, signals, message):
    sc = drive_scenario(drive["2.0"], tmp_path)
    with pytest.raises(ScenarioError, match=message):  # when read (a variable twice) or when built
        sc.replace("plant.signals", tomllib.loads(f"s = {signals}")["s"]).build()


def test_an_output_the_fmu_calculates_cannot_take_the_initial_state(drive, tmp_path):
    sc = drive_scenario(drive["2.0"], tmp_path).replace("plant.signals.q1", "phiB")
    with pytest.raises(ScenarioError, match=r"^initial: the plant cannot start there: .*'phiB'.*cannot be given a "
                       r"start value"):
        sc.build()


def _nonconforming(src: Path, dst: Path) -> Path:
    """The drive with M_B's start value removed: FMI requires one for an input (fmpy's validation says so)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                head, _, tail = text.partition('name="M_B"')
                cut = tail.index('start="0.0"')
                data = (head + 'name="M_B"' + tail[:cut] + tail[cut + len('start="0.0"'):]).encode()
            zout.writestr(info, data)
    return dst


def test_validate_false_loads_a_nonconforming_fmu_with_one_warning(drive, tmp_path):
    bad = _nonconforming(drive["2.0"], tmp_path / "Drive-fmi2.fmu")
    with pytest.raises(FMUError, match="does not validate: .*M_B.*validate=False"):
        load(bad, "me")
    with pytest.warns(FMUImportWarning) as caught:
        with load(bad, "me", validate=False) as block:
            assert block.input_labels == ["M_A", "M_B"]
    listed = [w for w in caught if "does not validate" in str(w.message)]
    assert len(listed) == 1 and "M_B" in str(listed[0].message)
    sc = drive_scenario(bad, tmp_path)
    with pytest.raises(ScenarioError, match="^plant.fmu: .*does not validate"):
        sc.build()
    loose = sc.replace("plant.validate", False)
    assert "validate = false" in loose.to_toml() and Scenario.from_toml_text(loose.to_toml()) == loose
    with pytest.warns(FMUImportWarning, match="does not validate, loaded anyway"):
        case = loose.build()
    assert case.plant_block.input_labels == ["tau1"]


def test_validate_must_be_a_boolean(drive, tmp_path):
    with pytest.raises(ScenarioError, match='^plant.validate: expected true or false, got "no"$'):
        drive_scenario(drive["2.0"], tmp_path, validate='"no"')
    with pytest.raises(balsi.InvalidArgumentError, match="^validate must be True or False"):
        load(drive["2.0"], "me", validate="no")  # type: ignore[arg-type]


def test_a_needed_signal_left_unmapped_says_how_to_map_it(drive, tmp_path):
    sc = drive_scenario(drive["2.0"], tmp_path).replace("plant.signals", {})
    with pytest.raises(ScenarioError, match=r"^plant: the plant block lacks the model's signals \['q1', 'qd1', "
                       r"'tau1'\] \(its inputs are \[\], its outputs \['phiA', 'wA', 'phiB', 'wB'\]\); "
                       r"map them with plant.signals"):
        sc.build()


def test_load_names_what_a_bad_rename_or_inputs_list_lacks(drive):
    with pytest.raises(balsi.InvalidArgumentError, match=r"^rename: Drive-fmi2.fmu has no variables \['M_C'\]; its "
                       r"inputs and outputs are \['M_A', 'M_B', 'phiA', 'phiB', 'wA', 'wB'\]$"):
        load(drive["2.0"], "me", rename={"M_C": "tau1"})
    with pytest.raises(balsi.InvalidArgumentError, match=r"^inputs: Drive-fmi2.fmu has no scalar real inputs \['J'\]; "
                       r"its inputs are \['M_A', 'M_B'\]$"):
        load(drive["2.0"], "me", inputs=["M_A", "J"])
    with pytest.raises(balsi.InvalidArgumentError, match="^inputs must be a list of FMU input names"):
        load(drive["2.0"], "me", inputs="M_A")  # type: ignore[arg-type]
    # Two FMU variables onto one balsi name: the signal would be ambiguous.
    with pytest.raises(balsi.InvalidArgumentError, match=r"signal names \['q1'\] are not unique after renaming"):
        load(drive["2.0"], "me", rename={"phiA": "q1", "phiB": "q1"})
