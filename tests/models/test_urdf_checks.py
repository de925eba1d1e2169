"""URDF files that pinocchio's reader would load wrongly: refused by name."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from balsi.core.errors import InvalidArgumentError
from balsi.models.urdf_checks import check_inertia

pytest.importorskip("pinocchio")

from balsi.models import RigidBodyModel  # noqa: E402

INERTIAL = '<inertial><origin xyz="0.5 0 0"/><mass value="{mass}"/><inertia {inertia}/></inertial>'
GOOD_INERTIA = 'ixx="0.01" ixy="0" ixz="0" iyy="0.12" iyz="0" izz="0.12"'


def two_link(tmp_path, *, mass1="1.0", inertia1=GOOD_INERTIA, joint2_extra="", axis2="0 0 1", link2_inertial=True,
             prolog=""):
    """A planar two-link URDF with the given first link and second joint, written to tmp_path."""
    inertial2 = INERTIAL.format(mass="2.0", inertia='ixx="0.02" ixy="0" ixz="0" iyy="0.25" iyz="0" izz="0.25"')
    text = textwrap.dedent(f"""\
        <?xml version="1.0"?>
        {prolog}
        <robot name="arm">
          <link name="base"/>
          <joint name="joint1" type="revolute">
            <parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>
            <limit lower="-3" upper="3" effort="1" velocity="1"/>
          </joint>
          <link name="link1">{INERTIAL.format(mass=mass1, inertia=inertia1)}</link>
          <joint name="joint2" type="revolute">
            <parent link="link1"/><child link="link2"/><origin xyz="1 0 0"/><axis xyz="{axis2}"/>
            <limit lower="-3" upper="3" effort="1" velocity="1"/>{joint2_extra}
          </joint>
          <link name="link2">{inertial2 if link2_inertial else ""}</link>
        </robot>
        """)
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    return path


def test_the_template_loads(tmp_path):
    assert RigidBodyModel.from_urdf(two_link(tmp_path)).n_dof == 2


@pytest.mark.parametrize("mass, shown", [("nan", "'nan'"), ("inf", "'inf'"), ("abc", "'abc'"), ("-1", "-1.0")])
def test_a_mass_that_is_not_finite_and_positive_is_refused_by_link(tmp_path, mass, shown):
    # nan used to load as mass 0 (urdfdom logs its error and carries on), and the loop hung.
    match = rf"link 'link1': mass expected a finite (positive )?number.*{shown}"
    with pytest.raises(InvalidArgumentError, match=match):
        RigidBodyModel.from_urdf(two_link(tmp_path, mass1=mass))


def test_a_negative_principal_moment_is_refused(tmp_path):
    # ixx = iyy = 0.1 with ixy = 0.2: principal moments -0.1, 0.1 (and izz) — by hand, (0.1 ± 0.2).
    inertia = 'ixx="0.1" ixy="0.2" ixz="0" iyy="0.1" iyz="0" izz="0.1"'
    with pytest.raises(InvalidArgumentError, match=r"link 'link1': the inertia is not positive semidefinite.*-0\.1"):
        RigidBodyModel.from_urdf(two_link(tmp_path, inertia1=inertia))


def test_moments_that_break_the_triangle_inequality_are_refused(tmp_path):
    inertia = 'ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.3"'
    with pytest.raises(InvalidArgumentError, match=r"link 'link1': .*triangle inequality 0\.1 \+ 0\.1 ≥ 0\.3"):
        RigidBodyModel.from_urdf(two_link(tmp_path, inertia1=inertia))


def test_inertias_of_real_bodies_pass_brute_force_point_clouds():
    # Independent oracle: the inertia of any cloud of point masses is physical by construction.
    rng = np.random.default_rng(3)
    for _ in range(200):
        pts = rng.normal(size=(rng.integers(1, 6), 3)) * rng.uniform(0.01, 2.0, size=3)
        m = rng.uniform(0.1, 3.0, size=len(pts))
        c = (m[:, None] * pts).sum(0) / m.sum()
        r = pts - c
        inertia = sum(mi * (ri @ ri * np.eye(3) - np.outer(ri, ri)) for mi, ri in zip(m, r))
        check_inertia(float(m.sum()), inertia, "cloud")
    check_inertia(1.0, np.zeros((3, 3)), "point mass")
    check_inertia(1.0, np.diag([0.0, 0.2, 0.2]), "thin rod")


def test_a_massless_inertial_needs_zero_inertia(tmp_path):
    with pytest.raises(InvalidArgumentError, match=r"link 'link1': mass is 0 but the inertia is not"):
        RigidBodyModel.from_urdf(two_link(tmp_path, mass1="0"))


def test_mimic_joints_are_refused_naming_both_joints(tmp_path):
    path = two_link(tmp_path, joint2_extra='<mimic joint="joint1" multiplier="2" offset="0"/>')
    with pytest.raises(InvalidArgumentError, match=r"joint 'joint2': mimics joint 'joint1'.*does not support mimic"):
        RigidBodyModel.from_urdf(path)


def test_a_mimic_joint_locked_with_its_leader_loads_and_inconsistent_locks_are_refused(tmp_path):
    path = two_link(tmp_path, joint2_extra='<mimic joint="joint1" multiplier="2" offset="0.1"/>')
    with pytest.raises(InvalidArgumentError, match=r"'joint2' mimics 'joint1' \(2·q \+ 0.1\), so it is locked at 0.7"):
        RigidBodyModel.from_urdf(path, locked_joints={"joint1": 0.3, "joint2": 0.0})
    # Both locked consistently: nothing moves, so nothing is left to build.
    with pytest.raises(InvalidArgumentError, match="no moving joint"):
        RigidBodyModel.from_urdf(path, locked_joints={"joint1": 0.3, "joint2": 0.7})


def test_a_zero_axis_is_refused(tmp_path):
    with pytest.raises(InvalidArgumentError, match=r"joint 'joint2' <axis>: xyz expected a non-zero direction"):
        RigidBodyModel.from_urdf(two_link(tmp_path, axis2="0 0 0"))


def test_a_nan_origin_is_refused(tmp_path):
    path = two_link(tmp_path)
    path.write_text(path.read_text().replace('<origin xyz="1 0 0"/>', '<origin xyz="1 nan 0"/>'))
    with pytest.raises(InvalidArgumentError, match=r"joint 'joint2' <origin>: xyz expected a finite number"):
        RigidBodyModel.from_urdf(path)


def test_joint_dynamics_are_the_joints_friction(tmp_path):
    # damping is viscous, friction Coulomb; a zero value declares no term.
    model = RigidBodyModel.from_urdf(two_link(tmp_path, joint2_extra='<dynamics damping="0.5" friction="0"/>'))
    assert model.friction == {"joint2": {"viscous": 0.5}}
    assert model.standard_parameter_names[-1] == "joint2.fv" and model.parameter_names[-1] == "joint2_fv"


@pytest.mark.parametrize("attr, text, match", [
    ("damping", "-0.1", r"joint 'joint2': <dynamics> damping expected a finite number >= 0, got '-0.1'"),
    ("friction", "nan", r"joint 'joint2': <dynamics> friction expected a finite number, got 'nan'"),
    ("damping", "x", r"joint 'joint2': <dynamics> damping expected a finite number, got 'x'"),
])
def test_bad_joint_dynamics_are_refused(tmp_path, attr, text, match):
    with pytest.raises(InvalidArgumentError, match=match):
        RigidBodyModel.from_urdf(two_link(tmp_path, joint2_extra=f'<dynamics {attr}="{text}"/>'))


def test_friction_on_a_fixed_joint_is_refused_and_a_locked_joints_is_dropped(tmp_path):
    path = two_link(tmp_path, joint2_extra='<dynamics damping="0.5"/>')
    tool = ('<joint name="tool" type="fixed"><parent link="link2"/><child link="tool0"/>'
            '<dynamics friction="{f}"/></joint><link name="tool0"/></robot>')
    text = path.read_text()
    path.write_text(text.replace("</robot>", tool.format(f="0.0")))
    assert RigidBodyModel.from_urdf(path).friction == {"joint2": {"viscous": 0.5}}  # a zero is harmless
    path.write_text(text.replace("</robot>", tool.format(f="0.2")))
    with pytest.raises(InvalidArgumentError, match=r"joint 'tool': <dynamics> friction='0.2' on a fixed joint"):
        RigidBodyModel.from_urdf(path)
    path.write_text(text)
    assert RigidBodyModel.from_urdf(path, locked_joints=["joint2"]).friction == {}


def test_a_joint_that_moves_no_mass_is_refused(tmp_path):
    # joint2 carries a massless link2: its row of M(q) is zero in every configuration.
    with pytest.raises(InvalidArgumentError, match=r"mass matrix is singular.*\['joint2'\] move no mass"):
        RigidBodyModel.from_urdf(two_link(tmp_path, link2_inertial=False))


def test_entity_declarations_are_refused(tmp_path):
    path = two_link(tmp_path, prolog='<!DOCTYPE robot [<!ENTITY m "1.0">]>')
    with pytest.raises(InvalidArgumentError, match=r"document type declaration"):
        RigidBodyModel.from_urdf(path)


def test_the_cli_names_the_key_and_the_link(tmp_path, capsys):
    from balsi.cli.main import main

    urdf = two_link(tmp_path, mass1="nan")
    sc = tmp_path / "sc.toml"
    sc.write_text(f'extends = "pendulum"\n[plant]\nurdf = "{urdf}"\n')
    assert main(["run", str(sc), "--out", str(tmp_path / "out"), "--no-figures", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "balsi run: error:" in err and "link 'link1': mass expected a finite number, got 'nan'" in err
    assert not (tmp_path / "out" / "summary.json").exists()


def test_base_parameter_units_follow_from_scaling_every_length(tmp_path):
    # Dimensional analysis as the oracle: with every length scaled by s, a parameter in kg·m^k
    # scales by s^k. Scale the three-link URDF (origins, centres of mass, inertias) and compare.
    import re

    from balsi.models import robots

    s = 1.7
    text = robots.robot_path("three_link_spatial").read_text()

    def scaled_xyz(m):
        return f'xyz="{" ".join(str(float(v) * s) for v in m.group(1).split())}"'

    def scaled_inertia(m):
        return f'{m.group(1)}="{float(m.group(2)) * s * s}"'

    text = re.sub(r'(?<=<origin )xyz="([^"]*)"', scaled_xyz, text)
    text = re.sub(r'(?<!<)\b(i[xyz]{2})="([^"]*)"', scaled_inertia, text)
    path = tmp_path / "scaled.urdf"
    path.write_text(text)
    base = robots.load_robot("three_link_spatial")
    big = RigidBodyModel.from_urdf(path)
    assert big.parameter_names == base.parameter_names
    power = {"kg": 0, "kg*m": 1, "kg*m^2": 2}
    expected = np.array([s ** power[base.parameter_units[n]] for n in base.parameter_names])
    np.testing.assert_allclose(big.base_parameters(), base.base_parameters() * expected, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("locks, shown", [({"joint2": float("nan")}, "nan"), ({"joint2": "a"}, "'a'")])
def test_a_lock_position_that_is_not_a_finite_number_is_refused(tmp_path, locks, shown):
    # nan used to reach pinocchio's reduced model and end in a LinAlgError traceback.
    match = rf"locked_joints\['joint2'\]: expected a finite position, got {shown}"
    with pytest.raises(InvalidArgumentError, match=match):
        RigidBodyModel.from_urdf(two_link(tmp_path), locked_joints=locks)


def test_a_path_that_is_not_a_path_is_refused():
    with pytest.raises(InvalidArgumentError, match="path: expected a path to a URDF file, got int"):
        RigidBodyModel.from_urdf(3)


def test_paper_theta_hat0_names_the_model_it_needs():
    from balsi.cases import paper_theta_hat0

    with pytest.raises(InvalidArgumentError, match="model: expected a TwoLinkArm"):
        paper_theta_hat0("x")


def test_the_ready_made_panda_loads_with_its_mimic_fingers_locked():
    from balsi.core.errors import MissingDependencyError
    from balsi.models import robots

    try:
        path = robots.robot_path("panda")
    except MissingDependencyError:
        pytest.skip("example-robot-data is not installed")
    with pytest.raises(InvalidArgumentError, match="mimics joint 'panda_finger_joint1'"):
        RigidBodyModel.from_urdf(path)  # the file as it is: refused
    arm = robots.load_robot("panda", locked_joints=["panda_joint7"])
    assert arm.n_dof == 6 and not any("finger" in j for j in arm.joint_names)
