"""The bad-input matrix of the command line, continued: the features a new user meets after the first
run — a plant's ``signals``, ``fmu describe`` and ``robot describe``, ``theta_hat0 = "model"`` and a
body's guess in physical form, friction and armature keys, ``fmu export-plant``,
``fmu export-controller SCENARIO --set`` and ``fmu export-loop``.

The rules are those of ``test_cli_bad_input_c.py`` (``support.cli_matrix.check_case``): exit
status 2, one line ``balsi CMD: error: KEY: expected …, got …``, no traceback, nothing written.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from support.cli_matrix import check_case

POSITIVE = "expected a positive number"
NON_NEGATIVE = "expected a non-negative number"
RUN = ["run", "paper", "--out", "o"]
RUN_FMU = ["run", "paper-fmu", "--out", "o"]
RUN_UR5 = ["run", "ur5-payload", "--out", "o"]
GUESS = "identifier.theta_hat0"
BODY = "a body's guess is its mass, centre of mass and inertia about the centre of mass"
RIGID = "expected the inertia of a rigid body about its centre of mass"
LOOP_PLANT = "SCENARIO: expected a plant that is the identification model (a built-in model or a URDF robot)"

_INERTIAL = '<inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>'
URDF = (f'<robot name="r"><link name="a"/><link name="b">{_INERTIAL}</link>'
        '<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>')


def extra_inputs(folder: Path) -> None:
    """Robot files and an empty FMU, besides the matrix's usual inputs."""
    (folder / "ok.urdf").write_text(URDF)
    (folder / "broken.urdf").write_text("<robot name='x'><link name='a'>")
    (folder / "nojoint.urdf").write_text("<robot name='x'><link name='a'/></robot>")
    (folder / "empty.fmu").write_bytes(b"")


def _set(base: list[str], *settings: str) -> list[str]:
    out = list(base)
    for s in settings:
        out += ["--set", s]
    return out


CASES = [
    # [plant] signals: balsi's names onto an FMU's variables
    (_set(RUN_FMU, 'plant.signals={tau1="nosuch"}'),
     'plant.signals.tau1: expected an input of TwoLinkArm-fmi2.fmu (tau1, tau2), got "nosuch"'),
    (_set(RUN_FMU, "plant.signals={tau1=3}"),
     "plant.signals.tau1: expected the name of a plant variable (a non-empty string), got 3"),
    (_set(RUN_FMU, 'plant.signals={tau1=""}'),
     'plant.signals.tau1: expected the name of a plant variable (a non-empty string), got ""'),
    (_set(RUN_FMU, 'plant.signals={zz="tau1"}'), "plant.signals.zz: unknown balsi signal; expected one of tau1"),
    (_set(RUN_FMU, 'plant.signals="abc"'), 'plant.signals: expected a table, got "abc"'),
    (_set(RUN_FMU, 'plant.signals={q1="q2"}'), "plant.signals.q1: TwoLinkArm-fmi2.fmu has an output named q1 too"),
    (_set(RUN_FMU, 'plant.signals={tau1="tau2",tau2="tau2"}'),
     'plant.signals.tau2: "tau2" is already the plant variable of plant.signals.tau1'),
    (_set(RUN, 'plant.signals={tau1="x"}'), "plant.signals: unknown key; expected one of model, m1"),
    (["sweep", "paper-fmu", "--out", "o", "--n", "2", "--vary", "plant.signals.tau1=values(1)"],
     "plant.signals.tau1: unknown key (not set in this scenario)"),
    # the FMU plant's other keys
    (_set(RUN_FMU, 'plant.validate="yes"'), 'plant.validate: expected true or false, got "yes"'),
    (_set(RUN_FMU, "plant.start_values={nosuch=1}"), "start_values: TwoLinkArm-fmi2.fmu has no variable 'nosuch'"),
    (_set(RUN_FMU, 'plant.start_values={m1="a"}'), 'plant.start_values.m1: expected a number or a boolean, got "a"'),
    (_set(RUN_FMU, "plant.theta_true=[1,2]"), 'plant.theta_true: expected "model" or a table of every parameter'),
    (_set(RUN_FMU, 'plant.fmu="builtin:Nosuch"'), 'plant.fmu: expected "builtin:NAME-fmi2" or "builtin:NAME-fmi3"'),
    (_set(RUN_FMU, "plant.friction={joint1={viscous=1}}"), "plant.friction: unknown key; expected one of fmu"),
    # fmu describe
    (["fmu", "describe"], "the following arguments are required: path"),
    (["fmu", "describe", ""], "argument path: expected a file, got an empty path"),
    (["fmu", "describe", "adir"], "FMU adir is not a file"),
    (["fmu", "describe", "/dev/null"], "FMU /dev/null is not a file"),
    (["fmu", "describe", "dangling.toml"], "FMU file dangling.toml does not exist"),
    (["fmu", "describe", "notes.txt"], "notes.txt is not an FMU: not a zip archive"),
    (["fmu", "describe", "empty.fmu"], "empty.fmu is not an FMU: not a zip archive"),
    (["fmu", "describe", "fake.fmu", "--json"], "fake.fmu is not an FMU: not a zip archive"),
    (["fmu", "check", ""], "argument path: expected a file, got an empty path"),
    (["fmu", "check", "fake.fmu", "--load"], "fake.fmu is not an FMU: not a zip archive"),
    # robot describe
    (["robot", "describe"], "the following arguments are required: urdf"),
    (["robot", "describe", ""], "argument urdf: expected a file, got an empty path"),
    (["robot", "describe", "adir"], "path: no URDF file at 'adir'"),
    (["robot", "describe", "/dev/null"], "path: no URDF file at '/dev/null'"),
    (["robot", "describe", "notes.txt"], "path: 'notes.txt' is not a valid URDF: syntax error"),
    (["robot", "describe", "broken.urdf"], "path: 'broken.urdf' is not a valid URDF: no element found"),
    (["robot", "describe", "nojoint.urdf"], "model: the robot has no moving joint"),
    (["robot", "describe", "builtin:nosuch"], "argument urdf: no robot 'nosuch'; expected one of ['two_link_planar'"),
    (["robot", "describe", "builtin:"], "argument urdf: no robot ''; expected one of"),
    (["robot", "describe", "ok.urdf", "--gravity", "a,b,c"],
     "argument --gravity: expected numbers separated by commas, got 'a,b,c'"),
    (["robot", "describe", "ok.urdf", "--gravity", "nan,0,0"],
     "--gravity: expected 3 finite numbers gx,gy,gz, got nan,0.0,0.0"),
    (["robot", "describe", "ok.urdf", "--gravity", "1e400,0,0"],
     "--gravity: expected 3 finite numbers gx,gy,gz, got inf,0.0,0.0"),
    (["robot", "describe", "ok.urdf", "--gravity", ""], "argument --gravity: expected at least one number"),
    # theta_hat0: "model", numbers, or a body in physical form
    (_set(RUN, f'{GUESS}="Model"'), f'{GUESS}: expected a table of initial estimates or "model"'),
    (_set(RUN, f'{GUESS}=""'), f'{GUESS}: expected a table of initial estimates or "model"'),
    (_set(RUN, f'{GUESS}=["model"]'), f'{GUESS}: expected a table of initial estimates or "model"'),
    (_set(RUN, f"{GUESS}={{}}"), f"{GUESS}: expected a guess for every unknown parameter, missing a1, a2, a3, a4"),
    (_set(RUN_UR5, f"{GUESS}={{payload={{mass=-1}}}}"), f"{GUESS}.payload.mass: {POSITIVE}, got -1"),
    (_set(RUN_UR5, f"{GUESS}={{payload={{mass=nan}}}}"), f"{GUESS}.payload.mass: {POSITIVE} (finite), got nan"),
    (_set(RUN_UR5, f"{GUESS}={{payload={{mass=0.2,com=[0,0]}}}}"), f"{GUESS}.payload.com: expected 3 numbers"),
    (_set(RUN_UR5, f"{GUESS}={{payload={{mass=0.2}}}}"), f"{GUESS}.payload.com: missing required key ({BODY})"),
    (_set(RUN_UR5, f"{GUESS}={{payload={{mass=0.2,zz=1}}}}"), f"{GUESS}.payload.zz: unknown key; expected one of"),
    (_set(RUN_UR5, f"{GUESS}={{payload={{mass=0.2,com=[0,0,0],inertia=[1,2,30]}}}}"),
     f"{GUESS}.payload.inertia: {RIGID} (principal moments 1, 2, 30 must be >= 0"),
    (_set(RUN_UR5, f"{GUESS}={{payload={{mass=0.2,com=[0,0,0],inertia=[-1,1,1]}}}}"),
     f"{GUESS}.payload.inertia: {RIGID} (principal moments -1, 1, 1"),
    (_set(RUN_UR5, f"{GUESS}={{payload={{mass=0.2,com=[0,0,0],inertia=[[1,0.5,0],[0,1,0],[0,0,1]]}}}}"),
     f"{GUESS}.payload.inertia: expected a symmetric 3x3 matrix"),
    (_set(RUN_UR5, f"{GUESS}={{nosuch={{mass=0.2,com=[0,0,0],inertia=[1e-3,1e-3,1e-3]}}}}"),
     f"{GUESS}.nosuch: unknown body; expected a parameter name or one of the bodies shoulder_link"),
    (_set(RUN_UR5, "plant.payload.inertia=[1,2,30]"), f"plant.payload.inertia: {RIGID}"),
    (_set(RUN_UR5, "plant.payload.mass=-1"), f"plant.payload.mass: {POSITIVE}, got -1"),
    (_set(RUN_UR5, 'plant.estimate=["nosuch"]'), "plant.estimate: unknown: 'nosuch' is neither a standard parameter"),
    (_set(RUN_UR5, 'plant.locked_joints=["nosuch"]'), "locked_joints: no joint 'nosuch'; joints are"),
    (_set(RUN_UR5, "plant.gravity=[0,0]"), "plant.gravity: expected 3 numbers, got [0, 0]"),
    # friction, armature, coulomb_velocity
    (_set(RUN, "plant.friction={joint1={viscous=-1}}"), f"plant.friction.joint1.viscous: {NON_NEGATIVE}, got -1"),
    (_set(RUN, "plant.friction={joint1={viscous=nan}}"), f"plant.friction.joint1.viscous: {NON_NEGATIVE} (finite)"),
    (_set(RUN, "plant.friction={joint1={viscous=true}}"), f"plant.friction.joint1.viscous: {NON_NEGATIVE}, got true"),
    (_set(RUN, "plant.friction={joint1={zz=1}}"), "plant.friction.joint1.zz: unknown key; expected one of viscous"),
    (_set(RUN, "plant.friction={joint9={viscous=1}}"), "plant.friction.joint9: unknown joint; expected one of joint1"),
    (_set(RUN, "plant.friction=3"), "plant.friction: expected a table, got 3"),
    (_set(RUN, "plant.friction={joint1=3}"), "plant.friction.joint1: expected a table, got 3"),
    (_set(RUN, "plant.friction={joint1={}}"),
     "plant.friction.joint1: expected viscous and/or coulomb, got an empty table"),
    (_set(RUN_UR5, "plant.friction={shoulder_pan_joint={}}"),
     "plant.friction.shoulder_pan_joint: expected viscous and/or coulomb, got an empty table"),
    (_set(RUN_UR5, "plant.friction={nosuch={viscous=1}}"), "RigidBodyModel.friction: unknown joint 'nosuch'"),
    (_set(RUN, "plant.armature={joint1=-1}"), f"plant.armature.joint1: {NON_NEGATIVE}, got -1"),
    (_set(RUN, 'plant.armature={joint1="a"}'), f'plant.armature.joint1: {NON_NEGATIVE}, got "a"'),
    (_set(RUN, "plant.armature=[1,2]"), "plant.armature: expected a table, got [1, 2]"),
    (_set(RUN, "plant.armature={joint1=inf}"), f"plant.armature.joint1: {NON_NEGATIVE} (finite), got inf"),
    (_set(RUN, "plant.coulomb_velocity=0"), f"plant.coulomb_velocity: {POSITIVE}, got 0"),
    (_set(RUN, "plant.coulomb_velocity=true"), f"plant.coulomb_velocity: {POSITIVE}, got true"),
    (_set(RUN, "plant.coulomb_velocity=nan"), f"plant.coulomb_velocity: {POSITIVE} (finite), got nan"),
    (["tune", "paper", "--out", "o", "--set", "plant.friction={joint1={}}"],
     "plant.friction.joint1: expected viscous and/or coulomb"),
    (["compare", "paper", "--out", "o", "--set", "plant.armature={joint1=-1}"], "plant.armature.joint1:"),
    (["linearise", "paper", "--set", "plant.friction={joint1={viscous=-1}}"], "plant.friction.joint1.viscous:"),
    (["sweep", "paper", "--out", "o", "--n", "2", "--vary", "plant.armature.joint1=values(1)"],
     "plant.armature: not set in this scenario"),
    # fmu export-plant
    (["fmu", "export-plant", "--out", "o"], "the following arguments are required: SCENARIO"),
    (["fmu", "export-plant", "nosuch", "--out", "o"], "scenario: no built-in scenario 'nosuch'"),
    (["fmu", "export-plant", "adir", "--out", "o"], "scenario: expected a .toml file, got the folder 'adir'"),
    (["fmu", "export-plant", "paper-fmu", "--out", "o"],
     "plant: expected a model or a URDF robot to export, got an FMU"),
    (["fmu", "export-plant", "paper", "--out", "o", "--name", "bad/../name"], "name: expected a C identifier"),
    (["fmu", "export-plant", "paper", "--out", "o", "--name", "3abc"], "name: expected a C identifier, got '3abc'"),
    (["fmu", "export-plant", "paper", "--out", "o", "--cs-step", "0"], "argument --cs-step: expected a positive"),
    (["fmu", "export-plant", "paper", "--out", "o", "--cs-step", "nan"], "argument --cs-step: expected a positive"),
    (["fmu", "export-plant", "paper", "--out", "o", "--fmi-version", "4"], "argument --fmi-version: FMI versions"),
    (["fmu", "export-plant", "paper", "--out", "notes.txt"], "--out notes.txt exists and is not a folder"),
    (_set(["fmu", "export-plant", "paper", "--out", "o"], "plant.m1=0"), "plant.m1: must be positive, got 0.0"),
    (_set(["fmu", "export-plant", "paper", "--out", "o"], "initial.q=[1]"),
     "initial.q: expected 2 values (one per joint), got 1"),
    (_set(["fmu", "export-plant", "paper", "--out", "o"], "initial.qd=[1,2,3]"),
     "initial.qd: expected 2 values (one per joint), got 3"),
    (_set(["fmu", "export-plant", "paper", "--out", "o"], "initial.q=[nan,0]"),
     "initial.q[0]: expected a number (finite), got nan"),
    (_set(["fmu", "export-plant", "pendulum", "--out", "o"], "plant.friction={joint1={viscous=-1}}"),
     "plant.friction.joint1.viscous:"),
    # fmu export-controller SCENARIO --set
    (_set(["fmu", "export-controller", "paper", "--out", "o"], "identifier.period=0"),
     'identifier.period: expected a positive number or "none", got 0'),
    (_set(["fmu", "export-controller", "paper", "--out", "o"], "controller.alpha=-1"), "controller.alpha: expected"),
    (_set(["fmu", "export-controller", "paper", "--out", "o"], "identifier.zz=1"), "identifier.zz: unknown key"),
    (_set(["fmu", "export-controller", "paper", "--out", "o"], f'{GUESS}="x"'), f"{GUESS}: expected a table"),
    (_set(["fmu", "export-controller", "paper", "--out", "o"], 'identifier.update="relaxed"', "identifier.gamma=0"),
     f"identifier.gamma: {POSITIVE}, got 0"),
    (_set(["fmu", "export-controller", "paper", "--out", "o"], 'reference.kind="zz"'),
     'reference.kind: expected one of "constant"'),
    (_set(["fmu", "export-controller", "paper", "--out", "o"], "model.friction={joint1={viscous=-1}}"),
     "model.friction.joint1.viscous:"),
    (_set(["fmu", "export-controller", "paper", "--out", "o"], 'identifier.parameter_set="box"'),
     "identifier.bounds: missing required key"),
    (_set(["fmu", "export-controller", "paper-fmu", "--out", "o"], 'plant.signals={tau1="x"}'),
     'plant.signals.tau1: expected an input of TwoLinkArm-fmi2.fmu (tau1, tau2), got "x"'),
    (["fmu", "export-controller", "paper", "--out", "o", "--step", "0"], "argument --step: expected a positive"),
    (["fmu", "export-controller", "paper", "--out", "o", "--step", "inf"], "argument --step: expected a positive"),
    (["fmu", "export-controller", "paper", "--out", "o", "--step", "30"],
     "--step: expected at most simulation.horizon = 20 s, got 30"),
    (["fmu", "export-controller", "paper", "--out", "o", "--host-delay", "2"], "argument --host-delay: invalid choice"),
    (["fmu", "export-controller", "nosuch", "--out", "o"], "scenario: no built-in scenario 'nosuch'"),
    # fmu export-loop
    (["fmu", "export-loop", "paper-fmu", "--out", "o"], f"{LOOP_PLANT}, got 'paper-fmu' whose plant is an FMU"),
    (["fmu", "export-loop", "paper", "--out", "o", "--step", "0"], "argument --step: expected a positive"),
    (["fmu", "export-loop", "paper", "--out", "o", "--stop-time", "-1"], "argument --stop-time: expected a positive"),
    (["fmu", "export-loop", "paper", "--out", "o", "--stop-time", "nan"], "argument --stop-time: expected a positive"),
    (["fmu", "export-loop", "paper", "--out", "o", "--step", "100"],
     "--step: expected at most the stop time 20 s (--stop-time, default simulation.horizon), got 100"),
    (["fmu", "export-loop", "paper", "--out", "o", "--step", "2", "--stop-time", "1"],
     "--step: expected at most the stop time 1 s"),
    (["fmu", "export-loop", "paper", "--out", "o", "--step", "0.003", "--stop-time", "1"],
     "the communication step 0.003 does not fit the horizon [0, 1]"),
    (["fmu", "export-loop", "paper", "--out", "o", "--fmi-version", "2,3"], "argument --fmi-version: invalid choice"),
    (_set(["fmu", "export-loop", "paper", "--out", "o"], "simulation.horizon=0"),
     f"simulation.horizon: {POSITIVE}, got 0"),
    (_set(["fmu", "export-loop", "paper", "--out", "o"], "initial.q=[1,2,3]"),
     "initial.q: expected 2 values (one per joint), got 3"),
    # fmu build
    (["fmu", "build", "--out", "o", "--model", "TwoLinkArm,TwoLinkArm"],
     "argument --model: expected names without repeats, got 'TwoLinkArm,TwoLinkArm' (TwoLinkArm more than once)"),
    (["fmu", "build", "--out", "o", "--model", "../../etc"], "model must be one of ['BouncingBall'"),
]


def _ids() -> list[str]:
    return [" ".join(argv)[:100] for argv, _ in CASES]


@pytest.mark.parametrize(("argv", "shown"), CASES, ids=_ids())
def test_bad_input_is_one_line_naming_it_and_writes_nothing(tmp_path, monkeypatch, capsys, argv, shown):
    monkeypatch.chdir(tmp_path)
    check_case(argv, shown, tmp_path, lambda: capsys.readouterr().err, extra_inputs)


@pytest.mark.parametrize(("gravity", "shown"), [("down", "--gravity: expected 3 numbers gx,gy,gz, got 'down'"),
                                                ([0.0, 0.0], "--gravity: expected 3 numbers gx,gy,gz, got 2"),
                                                ([float("nan"), 0, 0], "--gravity: expected 3 finite numbers")])
def test_describe_robot_in_python_refuses_a_bad_gravity(gravity, shown):
    from balsi.cli.robot import describe_robot
    from balsi.core.errors import InvalidArgumentError
    from balsi.models.robots import robot_path

    with pytest.raises(InvalidArgumentError, match="^" + shown.replace("(", r"\(")):
        describe_robot(robot_path("two_link_planar"), gravity)
