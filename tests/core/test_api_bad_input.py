"""The public Python API's bad-input matrix: models, controllers, references, identifier,
parameter sets, update laws, noise, solver options, ``simulate``, scenarios, sweeps and FMU
loading, each called with 0, negative, NaN, infinite, huge, text, boolean, list or wrong-kind
arguments. Each must raise a typed balsi error (a ``ValueError`` or ``TypeError`` as well) whose
message names the argument and what it expected, before any work is done.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

import balsi
from balsi.analysis import LocalExecutor, SlotineLiGains, SweepDesign, parse_distribution, run_sweep
from balsi.cases import paper_theta_hat0
from balsi.control import (
    CertaintyEquivalenceController,
    ConstantReference,
    MinimumJerkReference,
    QuadraticMargin,
    SinusoidalReference,
    TrackingLyapunov,
)
from balsi.core.errors import (
    BalsiError,
    FMUError,
    InvalidArgumentError,
    ParameterSetError,
    ScenarioError,
    SizeLimitError,
    WrongTypeError,
)
from balsi.hybrid import SimulationOptions
from balsi.identify import BaLSIIdentifier, Box, ExactUpdate, FixedEstimate, MomentumRegression, RelaxedUpdate
from balsi.models import BandLimitedNoise, Pendulum, RigidBodyModel, TwoLinkArm
from balsi.scenario import load_scenario

ARM = TwoLinkArm()
REG = MomentumRegression(ARM)
TH0 = paper_theta_hat0()
NAMES = list(ARM.parameter_names)


def _loop():  # type: ignore[no-untyped-def]
    blocks = [ARM.plant(name="arm"), ConstantReference([-math.pi / 2, 0.0]),
              CertaintyEquivalenceController(ARM, alpha=1.0, beta=1.0),
              BaLSIIdentifier(REG, TH0, unknown=["a1"], period=5.0)]
    return ct.interconnect(blocks, inputs=[], outputs=["q1", "q2"])


LOOP = _loop()
X0 = {"arm": [0.0, 0.5, -0.4, -0.1]}

# (label, call, error class, a fragment of the message naming the argument)
CASES = [
    ("TwoLinkArm(m1=nan)", lambda: TwoLinkArm(m1=math.nan), InvalidArgumentError, "TwoLinkArm.m1 must be a finite"),
    ("TwoLinkArm(m1='a')", lambda: TwoLinkArm(m1="a"), InvalidArgumentError, "TwoLinkArm.m1 must be a finite"),
    ("TwoLinkArm(m1=True)", lambda: TwoLinkArm(m1=True), InvalidArgumentError, "TwoLinkArm.m1 must be a finite"),
    ("TwoLinkArm(m1=[1,2])", lambda: TwoLinkArm(m1=[1, 2]), InvalidArgumentError, "TwoLinkArm.m1 must be a finite"),
    ("TwoLinkArm(l1=inf)", lambda: TwoLinkArm(l1=math.inf), InvalidArgumentError, "TwoLinkArm.l1 must be a finite"),
    ("TwoLinkArm(m1=0)", lambda: TwoLinkArm(m1=0.0), InvalidArgumentError, "TwoLinkArm.m1 must be positive"),
    ("TwoLinkArm(I1=-1)", lambda: TwoLinkArm(I1=-1.0), InvalidArgumentError, "TwoLinkArm.I1 must be >= 0"),
    ("TwoLinkArm(gravity_sign=0)", lambda: TwoLinkArm(gravity_sign=0), InvalidArgumentError, "gravity_sign must be"),
    ("Pendulum(m=0)", lambda: Pendulum(m=0), InvalidArgumentError, "Pendulum.m must be positive"),
    ("Pendulum(m=None)", lambda: Pendulum(m=None), InvalidArgumentError, "Pendulum.m must be a finite number"),
    ("Pendulum(g=True)", lambda: Pendulum(g=True), InvalidArgumentError, "Pendulum.g must be a finite number"),
    ("CE(alpha=-1)", lambda: CertaintyEquivalenceController(ARM, alpha=-1, beta=1), InvalidArgumentError,
     "alpha must be positive definite"),
    ("CE(alpha=nan)", lambda: CertaintyEquivalenceController(ARM, alpha=math.nan, beta=1), InvalidArgumentError,
     "alpha must be finite"),
    ("CE(alpha='x')", lambda: CertaintyEquivalenceController(ARM, alpha="x", beta=1), InvalidArgumentError,
     "alpha must be a scalar, a length-2 diagonal or an 2x2 matrix"),
    ("CE(alpha='2')", lambda: CertaintyEquivalenceController(ARM, alpha="2", beta=1), InvalidArgumentError,
     "alpha must be a scalar"),
    ("CE(alpha=True)", lambda: CertaintyEquivalenceController(ARM, alpha=True, beta=1), InvalidArgumentError,
     "alpha must be a scalar"),
    ("CE(alpha=[1,'a'])", lambda: CertaintyEquivalenceController(ARM, alpha=[1, "a"], beta=1), InvalidArgumentError,
     "alpha must be a scalar"),
    ("CE(beta=[1,2,3])", lambda: CertaintyEquivalenceController(ARM, alpha=1, beta=[1, 2, 3]), InvalidArgumentError,
     "beta as a diagonal must have length 2, got 3"),
    ("CE(beta=3x3)", lambda: CertaintyEquivalenceController(ARM, alpha=1, beta=np.eye(3)), InvalidArgumentError,
     "beta must be 2x2, got shape (3, 3)"),
    ("CE(model=3)", lambda: CertaintyEquivalenceController(3, alpha=1, beta=1), WrongTypeError,
     "model must be an EulerLagrangeModel, got int"),
    ("ConstantReference([nan, 0])", lambda: ConstantReference([math.nan, 0.0]), InvalidArgumentError,
     "q_des must be finite"),
    ("ConstantReference('ab')", lambda: ConstantReference("ab"), InvalidArgumentError, "q_des must be a vector"),
    ("ConstantReference('1.5')", lambda: ConstantReference("1.5"), InvalidArgumentError, "q_des must be a vector"),
    ("ConstantReference([True])", lambda: ConstantReference([True]), InvalidArgumentError, "q_des must be a vector"),
    ("ConstantReference([])", lambda: ConstantReference([]), InvalidArgumentError, "n_dof must be a positive int"),
    ("ConstantReference([[1]])", lambda: ConstantReference([[1.0, 2.0]]), InvalidArgumentError,
     "q_des must be a 1-D vector"),
    ("SinusoidalReference(frequency nan)", lambda: SinusoidalReference([1, 1], [math.nan, 1]), InvalidArgumentError,
     "frequency must be finite"),
    ("MinimumJerkReference(duration=0)", lambda: MinimumJerkReference([0, 0], [1, 1], duration=0),
     InvalidArgumentError, "duration must be a positive finite number"),
    ("MinimumJerkReference(duration=inf)", lambda: MinimumJerkReference([0, 0], [1, 1], duration=math.inf),
     InvalidArgumentError, "duration must be a positive finite number"),
    ("MinimumJerkReference(duration='1')", lambda: MinimumJerkReference([0, 0], [1, 1], duration="1"),
     InvalidArgumentError, "duration must be a positive number"),
    ("QuadraticMargin(-1)", lambda: QuadraticMargin(-1), InvalidArgumentError, "gain must be a positive finite"),
    ("QuadraticMargin(nan)", lambda: QuadraticMargin(math.nan), InvalidArgumentError, "gain must be a positive"),
    ("QuadraticMargin(True)", lambda: QuadraticMargin(True), InvalidArgumentError, "gain must be a positive number"),
    ("TrackingLyapunov(-1, 1)", lambda: TrackingLyapunov(-1, 1), InvalidArgumentError,
     "position_weight must be a positive finite number"),
    ("TrackingLyapunov(1, [1, 2])", lambda: TrackingLyapunov(1, [1, 2]), InvalidArgumentError,
     "velocity_weight must be a positive number"),
    ("BaLSI(period=0)", lambda: BaLSIIdentifier(REG, TH0, period=0), InvalidArgumentError, "period must be positive"),
    ("BaLSI(period=-1)", lambda: BaLSIIdentifier(REG, TH0, period=-1), InvalidArgumentError, "period must be positive"),
    ("BaLSI(period=nan)", lambda: BaLSIIdentifier(REG, TH0, period=math.nan), InvalidArgumentError,
     "period must be positive"),
    ("BaLSI(period='5')", lambda: BaLSIIdentifier(REG, TH0, period="5"), InvalidArgumentError,
     "period: expected a positive number of seconds or None, got '5'"),
    ("BaLSI(period=True)", lambda: BaLSIIdentifier(REG, TH0, period=True), InvalidArgumentError,
     "period: expected a positive number of seconds or None, got True"),
    ("BaLSI(theta0 short)", lambda: BaLSIIdentifier(REG, [1.0, 2.0], period=5), InvalidArgumentError,
     "theta0 must have length 7, got length 2"),
    ("BaLSI(theta0 nan)", lambda: BaLSIIdentifier(REG, [math.nan] * 7, period=5), InvalidArgumentError,
     "theta0 must be finite"),
    ("BaLSI(theta0 text)", lambda: BaLSIIdentifier(REG, ["1"] * 7, period=5), InvalidArgumentError,
     "theta0 must be a vector of numbers"),
    ("BaLSI(unknown=['zz'])", lambda: BaLSIIdentifier(REG, TH0, unknown=["zz"], period=5), InvalidArgumentError,
     "unknown: unknown name 'zz'"),
    ("BaLSI(unknown=[])", lambda: BaLSIIdentifier(REG, TH0, unknown=[], period=5), InvalidArgumentError,
     "unknown must name at least one parameter"),
    ("BaLSI(unknown repeated)", lambda: BaLSIIdentifier(REG, TH0, unknown=["a1", "a1"], period=5),
     InvalidArgumentError, "unknown: repeated entries"),
    ("BaLSI(regression=arm)", lambda: BaLSIIdentifier(ARM, TH0, period=5), WrongTypeError,
     "regression must be a RegressionModel, got TwoLinkArm"),
    ("MomentumRegression(3)", lambda: MomentumRegression(3), WrongTypeError, "model must be an EulerLagrangeModel"),
    ("MomentumRegression('arm')", lambda: MomentumRegression("arm"), WrongTypeError,
     "model must be an EulerLagrangeModel, got str"),
    ("Box(lower > upper)", lambda: Box([1.0] * 7, [0.0] * 7), ParameterSetError, "Box is empty: lower > upper"),
    ("Box(nan)", lambda: Box([math.nan] * 7, [1.0] * 7), InvalidArgumentError, "Box bounds must not be NaN"),
    ("RelaxedUpdate(gamma=-1)", lambda: RelaxedUpdate(gamma=-1), InvalidArgumentError,
     "gamma must be a positive finite number"),
    ("RelaxedUpdate(gamma=nan)", lambda: RelaxedUpdate(gamma=math.nan), InvalidArgumentError, "gamma must be a"),
    ("RelaxedUpdate(gamma='1')", lambda: RelaxedUpdate(gamma="1"), InvalidArgumentError, "gamma must be a positive"),
    ("ExactUpdate(fallback='x')", lambda: ExactUpdate(fallback="x"), InvalidArgumentError,
     "fallback: expected one of ('relaxed', 'error'), got 'x'"),
    ("FixedEstimate(nan)", lambda: FixedEstimate([math.nan] * 7, NAMES), InvalidArgumentError, "must be finite"),
    ("BandLimitedNoise(std=-1)", lambda: BandLimitedNoise(-1, 2), InvalidArgumentError, "std must be finite and >= 0"),
    ("BandLimitedNoise(n_channels=0)", lambda: BandLimitedNoise(0.1, 0), InvalidArgumentError,
     "n_channels must be a positive int"),
    ("BandLimitedNoise(bandwidth=inf)", lambda: BandLimitedNoise(0.1, 2, bandwidth=math.inf), InvalidArgumentError,
     "bandwidth must be a positive number of Hz"),
    ("BandLimitedNoise(components=10**12)", lambda: BandLimitedNoise(0.1, 2, components=10**12), SizeLimitError,
     "components: expected at most 100,000 cosines per channel"),
    ("BandLimitedNoise(components=True)", lambda: BandLimitedNoise(0.1, 2, components=True), InvalidArgumentError,
     "components must be a positive int"),
    ("BandLimitedNoise(seed=1.5)", lambda: BandLimitedNoise(0.1, 2, seed=1.5), InvalidArgumentError,
     "seed must be an int"),
    ("SimulationOptions(rtol=2)", lambda: SimulationOptions(rtol=2), InvalidArgumentError, "rtol must be below 1"),
    ("SimulationOptions(rtol=1)", lambda: SimulationOptions(rtol=1.0), InvalidArgumentError, "rtol must be below 1"),
    ("SimulationOptions(rtol=0)", lambda: SimulationOptions(rtol=0), InvalidArgumentError,
     "rtol must be positive and finite"),
    ("SimulationOptions(rtol=True)", lambda: SimulationOptions(rtol=True), InvalidArgumentError,
     "rtol must be positive and finite"),
    ("SimulationOptions(method='x')", lambda: SimulationOptions(method="x"), InvalidArgumentError,
     "method must be one of"),
    ("SimulationOptions(max_step=0)", lambda: SimulationOptions(max_step=0), InvalidArgumentError,
     "max_step must be a positive number"),
    ("SimulationOptions(first_step=-1)", lambda: SimulationOptions(first_step=-1), InvalidArgumentError,
     "first_step must be a positive number"),
    ("SimulationOptions(backend='x')", lambda: SimulationOptions(backend="x"), InvalidArgumentError,
     "backend must be one of"),
    ("SimulationOptions(wall_time=0)", lambda: SimulationOptions(wall_time=0), InvalidArgumentError,
     "wall_time must be a positive number"),
    ("SimulationOptions(atol=[])", lambda: SimulationOptions(atol=[]), InvalidArgumentError,
     "atol must be positive and finite"),
    ("SimulationOptions(atol='a')", lambda: SimulationOptions(atol="a"), InvalidArgumentError,
     "atol must be positive and finite"),
    ("SimulationOptions(max_state=nan)", lambda: SimulationOptions(max_state=math.nan), InvalidArgumentError,
     "max_state must be a positive number"),
    ("SimulationOptions(max_events_per_instant=2.5)", lambda: SimulationOptions(max_events_per_instant=2.5),
     InvalidArgumentError, "max_events_per_instant must be a positive int"),
    ("simulate(horizon=0)", lambda: balsi.simulate(LOOP, X0, 0.0), InvalidArgumentError,
     "horizon must be positive and finite"),
    ("simulate(horizon=-1)", lambda: balsi.simulate(LOOP, X0, -1.0), InvalidArgumentError, "horizon must be positive"),
    ("simulate(horizon=nan)", lambda: balsi.simulate(LOOP, X0, math.nan), InvalidArgumentError, "horizon must be"),
    ("simulate(horizon=inf)", lambda: balsi.simulate(LOOP, X0, math.inf), InvalidArgumentError, "horizon must be"),
    ("simulate(horizon='a')", lambda: balsi.simulate(LOOP, X0, "a"), InvalidArgumentError,
     "horizon: expected a number of seconds, got 'a'"),
    ("simulate(horizon=True)", lambda: balsi.simulate(LOOP, X0, True), InvalidArgumentError,
     "horizon: expected a number of seconds, got True"),
    ("simulate(horizon=[1, 2])", lambda: balsi.simulate(LOOP, X0, [1, 2]), InvalidArgumentError,
     "horizon: expected a number of seconds, got [1, 2]"),
    ("simulate(horizon=None)", lambda: balsi.simulate(LOOP, X0, None), InvalidArgumentError, "horizon is required"),
    ("simulate(t0='0')", lambda: balsi.simulate(LOOP, X0, 1.0, t0="0"), InvalidArgumentError,
     "t0: expected a number of seconds, got '0'"),
    ("simulate(x0 unknown block)", lambda: balsi.simulate(LOOP, {"nope": [0, 0, 0, 0]}, 1.0), InvalidArgumentError,
     "initial state given for unknown blocks ['nope']"),
    ("simulate(x0 short)", lambda: balsi.simulate(LOOP, {"arm": [0.0]}, 1.0), InvalidArgumentError,
     "initial state of arm must have length 4, got length 1"),
    ("simulate(x0 nan)", lambda: balsi.simulate(LOOP, {"arm": [math.nan, 0, 0, 0]}, 1.0), InvalidArgumentError,
     "initial state of arm must be finite"),
    ("simulate(x0 text)", lambda: balsi.simulate(LOOP, "abc", 1.0), InvalidArgumentError,
     "x0 must be a vector of numbers"),
    ("simulate(x0 number)", lambda: balsi.simulate(LOOP, 3, 1.0), InvalidArgumentError, "x0 must have length"),
    ("simulate(system=3)", lambda: balsi.simulate(3, X0, 1.0), InvalidArgumentError,
     "system must be a python-control I/O system or a case, got int"),
    ("simulate(t_eval outside)", lambda: balsi.simulate(LOOP, X0, 1.0, t_eval=[0, 2]), InvalidArgumentError,
     "t_eval must be increasing and within [0.0, 1.0]"),
    ("simulate(t_eval nan)", lambda: balsi.simulate(LOOP, X0, 1.0, t_eval=[0, math.nan]), InvalidArgumentError,
     "t_eval must be finite"),
    ("simulate(t_eval decreasing)", lambda: balsi.simulate(LOOP, X0, 1.0, t_eval=[0.5, 0.1]), InvalidArgumentError,
     "t_eval must be increasing"),
    ("simulate(rtol=-1)", lambda: balsi.simulate(LOOP, X0, 1.0, rtol=-1), InvalidArgumentError,
     "rtol must be positive and finite"),
    ("simulate(rtol=5)", lambda: balsi.simulate(LOOP, X0, 1.0, rtol=5.0), InvalidArgumentError, "rtol must be below 1"),
    ("simulate(progress=3)", lambda: balsi.simulate(LOOP, X0, 1.0, progress=3), InvalidArgumentError,
     "progress must be a callable"),
    ("load_scenario(3)", lambda: load_scenario(3), ScenarioError, "scenario: expected a built-in scenario's name"),
    ("load_scenario('')", lambda: load_scenario(""), ScenarioError,
     "scenario: expected a built-in scenario's name or a path to a .toml file, got ''"),
    ("load_scenario('/')", lambda: load_scenario("/"), ScenarioError,
     "scenario: expected a .toml file, got the folder"),
    ("load_scenario('/proc/version')", lambda: load_scenario("/proc/version"), ScenarioError, "/proc/version"),
    ("Scenario.replace(3, 1)", lambda: load_scenario("paper").replace(3, 1), ScenarioError,
     "3: expected a dotted key such as identifier.period"),
    ("Scenario.replace('', 1)", lambda: load_scenario("paper").replace("", 1), ScenarioError,
     ": expected a dotted key"),
    ("Scenario.replace(object())", lambda: load_scenario("paper").replace("simulation.horizon", object()),
     ScenarioError, "simulation.horizon: expected a positive number"),
    ("Scenario.replace(np array)", lambda: load_scenario("paper").replace("simulation.horizon", np.array([1.0, 2.0])),
     ScenarioError, "simulation.horizon: expected a positive number, got [1.0, 2.0]"),
    ("Scenario.replace(np.nan)", lambda: load_scenario("paper").replace("simulation.horizon", np.float64("nan")),
     ScenarioError, "simulation.horizon: expected a positive number (finite), got nan"),
    ("Scenario.get('nokey')", lambda: load_scenario("paper").get("nokey"), ScenarioError, "nokey: unknown key"),
    ("Scenario.get(3)", lambda: load_scenario("paper").get(3), ScenarioError, "3: expected a dotted key"),
    ("paper_theta_hat0(3)", lambda: paper_theta_hat0(3), InvalidArgumentError,
     "model: expected a TwoLinkArm (the paper's arm), got int"),
    ("parse_distribution('x')", lambda: parse_distribution("x"), InvalidArgumentError,
     "expected a distribution such as uniform(LO, HI)"),
    ("parse_distribution('uniform(1)')", lambda: parse_distribution("uniform(1)"), InvalidArgumentError,
     "uniform() takes 2 arguments (LO, HI), got 1"),
    ("parse_distribution(3)", lambda: parse_distribution(3), InvalidArgumentError, "expected a distribution"),
    ("run_sweep(a grid of 1e9 cells)", lambda: run_sweep(
        load_scenario("paper"), SweepDesign.for_scenario(load_scenario("paper"), 1, {
            "controller.alpha": "grid(1, 2, 1000000000)"}), "sweep"), SizeLimitError,
     "expected at most 200,000 runs in one sweep, got 1,000,000,000"),
    ("LocalExecutor(-1)", lambda: LocalExecutor(-1), InvalidArgumentError, "workers must be a positive int, got -1"),
    ("LocalExecutor('a')", lambda: LocalExecutor("a"), InvalidArgumentError, "workers must be a positive int"),
    ("LocalExecutor(True)", lambda: LocalExecutor(True), InvalidArgumentError, "workers must be a positive int"),
    ("LocalExecutor(10**6)", lambda: LocalExecutor(10**6), SizeLimitError, "workers: expected at most"),
    ("SlotineLiGains(gamma=0)", lambda: SlotineLiGains(None, 10.0, 0.0), InvalidArgumentError,
     "gamma must be a positive finite number"),
    ("SlotineLiGains(kd='a')", lambda: SlotineLiGains(None, "a", 5.0), InvalidArgumentError,
     "kd must be a scalar, a per-joint list or a matrix of finite numbers"),
    ("fmi.load('missing.fmu')", lambda: balsi.fmi.load("missing.fmu", "me"), FMUError,
     "FMU file missing.fmu does not exist"),
    ("fmi.load('/tmp')", lambda: balsi.fmi.load("/tmp", "me"), FMUError, "FMU /tmp is not a file"),
    ("fmi.load(3)", lambda: balsi.fmi.load(3, "me"), WrongTypeError,
     "path: expected the path of an .fmu file, got int"),
    ("fmi.load(interface='xx')", lambda: balsi.fmi.load("missing.fmu", "xx"), InvalidArgumentError,
     "interface must be 'me' (Model Exchange) or 'cs' (Co-Simulation)"),
    ("fmi.load(me with step)", lambda: balsi.fmi.load("missing.fmu", "me", step=0.1), InvalidArgumentError,
     "step is the co-simulation communication step"),
    ("fmi.load(tolerance=-1)", lambda: balsi.fmi.load("missing.fmu", "cs", tolerance=-1.0), InvalidArgumentError,
     "tolerance must be a positive finite number"),
    ("fmi.load(name='')", lambda: balsi.fmi.load("missing.fmu", "me", name=""), InvalidArgumentError,
     "name must be a non-empty string"),
    ("fmi.load(priorities=(2, 1))", lambda: balsi.fmi.load("missing.fmu", "me", priorities=(2, 1)),
     InvalidArgumentError, "priorities must be two increasing ints"),
    ("RigidBodyModel.from_urdf('missing')", lambda: RigidBodyModel.from_urdf("missing.urdf"), InvalidArgumentError,
     "path: no URDF file at 'missing.urdf'"),
    ("RigidBodyModel.from_urdf('/tmp')", lambda: RigidBodyModel.from_urdf("/tmp"), InvalidArgumentError,
     "path: no URDF file at '/tmp'"),
    ("RigidBodyModel.from_urdf('/proc/version')", lambda: RigidBodyModel.from_urdf("/proc/version"),
     InvalidArgumentError, "path: '/proc/version' is not a valid URDF"),
    ("RigidBodyModel.from_urdf(3)", lambda: RigidBodyModel.from_urdf(3), InvalidArgumentError,
     "path: expected a path to a URDF file, got int"),
    ("TwoLinkArm(friction={'joint1': {}})", lambda: TwoLinkArm(friction={"joint1": {}}), InvalidArgumentError,
     "TwoLinkArm.friction.joint1: expected a table with keys viscous, coulomb, got an empty table"),
    ("Pendulum(armature=[0.1])", lambda: Pendulum(armature=[0.1]), InvalidArgumentError,
     "Pendulum.armature: expected a mapping of joint names (joint1), got list"),
    ("Pendulum(coulomb_velocity='a')", lambda: Pendulum(coulomb_velocity="a"), InvalidArgumentError,
     "Pendulum.coulomb_velocity: expected a finite number > 0, got 'a'"),
]


@pytest.mark.parametrize(("call", "error", "shown"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_arguments_raise_a_typed_error_naming_them(tmp_path, monkeypatch, call, error, shown):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(error) as info:
        call()
    assert isinstance(info.value, BalsiError) and isinstance(info.value, (ValueError, RuntimeError))
    assert shown in str(info.value), str(info.value)
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_wrong_kinds_of_object_are_type_errors_too():
    # code that catches Python's TypeError for a wrong kind of object keeps working
    with pytest.raises(TypeError, match="EulerLagrangeModel"):
        MomentumRegression(3)
