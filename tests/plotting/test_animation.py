"""balsi animate / balsi.plotting.animate: poses against pinocchio, the page in a headless browser, size."""

from __future__ import annotations

import base64
import csv
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

import balsi
from balsi.cli.main import main
from balsi.core.errors import InvalidArgumentError
from balsi.plotting.animation import animate, sample_rows

from support import browser


def page_data(path: Path) -> dict:
    text = path.read_text(encoding="utf-8")
    blob = re.search(r'<script type="application/json" id="balsi-data">(.*?)</script>', text, re.S)
    assert blob is not None
    return json.loads(blob.group(1).replace("<\\/", "</"))


def f64(text: str, n_bodies: int) -> np.ndarray:
    return np.frombuffer(base64.b64decode(text), dtype="<f8").reshape(-1, n_bodies, 3, 4)


def csv_rows(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    head = [h.split(" [")[0] for h in rows[0]]
    return head, np.array([[float(v) for v in r[:-1]] for r in rows[1:]])


def run_dir(tmp: Path, scenario: str, *sets: str) -> Path:
    out = tmp / scenario
    args = ["run", scenario, "--out", str(out), "--no-figures", "--quiet"]
    for s in sets:
        args += ["--set", s]
    assert main(args) == 0
    assert main(["animate", str(out), "--quiet"]) == 0
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    pytest.importorskip("pinocchio")
    tmp = tmp_path_factory.mktemp("anim")
    return {"three-link": run_dir(tmp, "three-link", "simulation.horizon=6"),
            "ur5-payload": run_dir(tmp, "ur5-payload")}


def pinocchio_poses(urdf: Path, q: np.ndarray) -> np.ndarray:
    """data.oMi of every joint, from a model read afresh from the URDF."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    out = np.empty((len(q), model.njoints - 1, 3, 4))
    for k, row in enumerate(q):
        pin.forwardKinematics(model, data, row)
        for j in range(1, model.njoints):
            out[k, j - 1] = data.oMi[j].homogeneous[:3, :]
    return out


@pytest.mark.slow
@pytest.mark.parametrize("scenario,robot", [("three-link", "three_link_spatial"), ("ur5-payload", "ur5_like")])
def test_poses_are_pinocchio_forward_kinematics(runs: dict[str, Path], scenario: str, robot: str) -> None:
    from balsi.models.robots import robot_path

    d = runs[scenario]
    data = page_data(d / "animation.html")
    head, table = csv_rows(d / "trajectory.csv")
    rows = np.array(data["rows"])
    assert np.array_equal(table[rows, 0], np.array(data["t"]))  # the frames are recorded rows, not interpolations
    n = data["n_bodies"]
    q_cols = [head.index(f"q{i + 1}") for i in range(n)]
    e_cols = [head.index(f"e_q{i + 1}") for i in range(n)]
    expected = pinocchio_poses(robot_path(robot), table[rows][:, q_cols])
    assert np.abs(f64(data["poses"], n) - expected).max() < 1e-9
    # the ghost is the reference pose: the same kinematics at q − e
    ghost = f64(data["ghost"], n)
    ref = pinocchio_poses(robot_path(robot), table[rows][:, q_cols] - table[rows][:, e_cols])
    assert np.abs(ghost - ref[: len(ghost)]).max() < 1e-9
    # every event instant is there, both the row before and after the jump
    assert {round(e["t"], 9) for e in data["events"]} <= {round(t, 9) for t in data["t"]}
    assert len(data["events"]) == len(json.loads((d / "summary.json").read_text())["events"]) > 0


@pytest.mark.slow
def test_twenty_second_ur5_with_meshes_is_small(tmp_path: Path) -> None:
    pytest.importorskip("pinocchio")
    from balsi.models.robots import available_robots

    if "ur5" not in available_robots():
        pytest.skip("example-robot-data not installed")
    d = run_dir(tmp_path, "ur5-payload", "plant.urdf=builtin:ur5")
    page = d / "animation.html"
    data = page_data(page)
    assert data["shapes"] == "urdf visuals"
    assert data["t"][-1] == pytest.approx(20.0)
    assert page.stat().st_size < 10e6
    assert len(data["meshes"]) >= 7  # the UR5's seven visual meshes (plus the payload's ball)


def test_decimated_ur5_meshes_keep_their_shape() -> None:
    pin = pytest.importorskip("pinocchio")
    from scipy.spatial import cKDTree

    from balsi.models.robots import available_robots, robot_path
    from balsi.plotting.meshes import MAX_TRIANGLES, decimate, fcl_mesh

    if "ur5" not in available_robots():
        pytest.skip("example-robot-data not installed")
    path = robot_path("ur5")
    model = pin.buildModelFromUrdf(str(path))
    geom = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.VISUAL,
                                 package_dirs=[str(p) for p in path.resolve().parents][:6])
    for obj in geom.geometryObjects:
        v, f = fcl_mesh(obj.geometry)
        dv, df = decimate((v, f))
        assert len(df) <= min(MAX_TRIANGLES, len(f))
        # the outline stays: the same bounding box to 5 mm, every kept vertex within 5 mm of an original one
        assert np.abs(dv.min(axis=0) - v.min(axis=0)).max() < 5e-3
        assert np.abs(dv.max(axis=0) - v.max(axis=0)).max() < 5e-3
        assert cKDTree(v).query(dv)[0].max() < 5e-3, obj.name


def test_links_without_visuals_get_simple_geometry(tmp_path: Path) -> None:
    pytest.importorskip("pinocchio")
    from balsi.models import RigidBodyModel
    from balsi.models.robots import available_robots, robot_path
    from balsi.plotting.scene import robot_scene

    if "ur5" not in available_robots():
        pytest.skip("example-robot-data not installed")
    text = robot_path("ur5").read_text(encoding="utf-8")
    start = text.index('<link name="forearm_link">')
    cut = text.index("<visual>", start), text.index("</visual>", start) + len("</visual>")
    text = text[: cut[0]] + text[cut[1]:]  # the forearm without its mesh
    robots_dir = robot_path("ur5").parents[2]
    text = text.replace("package://example-robot-data/robots/", f"{robots_dir}/")
    urdf = tmp_path / "ur5_no_forearm.urdf"
    urdf.write_text(text, encoding="utf-8")
    model = RigidBodyModel.from_urdf(urdf)
    scene = robot_scene(model, urdf)
    assert scene.source == "urdf visuals and simple link geometry"
    forearm = scene.body_names.index("elbow_joint")
    meshes_of = {b: {p.mesh for p in scene.parts if p.body == b} for b in range(len(scene.body_names))}
    simple = {scene.add_mesh(k, lambda: (np.zeros((0, 3)), np.zeros((0, 3), int))) for k in ("cylinder", "box")}
    assert meshes_of[forearm] and meshes_of[forearm] <= simple  # rods and a drum, no mesh
    assert all(meshes_of[b] - simple for b in meshes_of if b != forearm)  # every other link has its mesh


def test_two_link_arm_drawn_from_its_lengths(tmp_path: Path) -> None:
    case = balsi.load_scenario("paper").replace("simulation.horizon", 1.0).build()
    res = balsi.simulate(case)
    anim = animate(res, case)
    poses = f64(anim.data["poses"], 2)
    q = np.column_stack([res.output("q1"), res.output("q2")])[anim.data["rows"]]
    arm = case.model
    # the elbow sits l1 from the shoulder; link 2 turned by q2 about the common joint axis
    assert np.allclose(np.linalg.norm(poses[:, 1, :, 3] - poses[:, 0, :, 3], axis=1), arm.l1, atol=1e-12)
    rel = np.einsum("kji,kjl->kil", poses[:, 0, :, :3], poses[:, 1, :, :3])
    assert np.allclose(rel[:, 0, 0], np.cos(q[:, 1]), atol=1e-12)
    assert np.allclose(rel[:, 1, 0], np.sin(q[:, 1]), atol=1e-12)
    # gravity points down in the picture: +y of the paper's plane (σ = −1) is −z
    assert np.allclose(poses[:, 1, 2, 3], -arm.l1 * np.sin(q[:, 0]), atol=1e-12)
    html = anim._repr_html_()
    assert html.startswith("<iframe srcdoc=") and "balsi-data" in html
    out = anim.save(tmp_path / "a.html")
    assert out.read_text(encoding="utf-8") == anim.html


def test_hand_wired_loop_with_a_model() -> None:
    import control as ct

    from balsi.control import CertaintyEquivalenceController, ConstantReference
    from balsi.identify import BaLSIIdentifier, MomentumRegression
    from balsi.models import TwoLinkArm

    arm = TwoLinkArm()
    theta0 = arm.base_parameters() * 0.5
    blocks = [arm.plant(name="arm"), ConstantReference([-math.pi / 2, 0.0]),
              CertaintyEquivalenceController(arm, alpha=1.0, beta=1.0),
              BaLSIIdentifier(MomentumRegression(arm), theta0, unknown=["a1", "a2"], period=0.5)]
    loop = ct.interconnect(blocks, inputs=[], outputs=["q1", "q2", "e_q1", "e_q2", "a1_hat", "a2_hat"])
    res = balsi.simulate(loop, {"arm": [0.0, math.pi / 6, -0.4, -0.1]}, 1.2)
    anim = animate(res, model=arm)
    data = anim.data
    assert [s["name"] for s in data["panels"][1]["series"]] == ["a1", "a2"]
    assert len(data["events"]) == len([e for e in res.events if "rank" in e.info]) >= 2
    assert {round(e["t"], 9) for e in data["events"]} <= {round(t, 9) for t in data["t"]}
    q = np.column_stack([res.output("q1"), res.output("q2")])[data["rows"]]
    poses = f64(data["poses"], 2)
    assert np.allclose(poses[:, 1, 0, 3], arm.l1 * np.cos(q[:, 0]), atol=1e-12)
    with pytest.raises(InvalidArgumentError, match="source: expected the outputs q, e_q and the estimates"):
        animate(balsi.simulate(ct.interconnect(blocks, inputs=[], outputs=["q1", "q2"]),
                               {"arm": [0.0, 0.0, 0.0, 0.0]}, 0.1), model=arm)


def test_pendulum_hangs_down_at_zero() -> None:
    case = balsi.load_scenario("pendulum").replace("simulation.horizon", 0.5).build()
    res = balsi.simulate(case)
    anim = animate(res, case, fps=10)
    poses = f64(anim.data["poses"], 1)
    q = res.output("q1")[anim.data["rows"]]
    axis = poses[:, 0, :, 0]  # the link's direction
    assert np.allclose(axis, np.column_stack((np.sin(q), np.zeros_like(q), -np.cos(q))), atol=1e-12)


def test_moving_reference_ghost_follows_the_reference() -> None:
    from balsi.scenario import Scenario

    text = balsi.load_scenario("pendulum").replace("simulation.horizon", 2.0).to_toml()
    sinusoid = '[reference]\nkind = "sinusoid"\namplitude = [0.4]\nfrequency = [2.0]\noffset = [1.0]\n\n'
    text = re.sub(r"\[reference\]\n(?:[^\[\n].*\n|\n)*", sinusoid, text)  # up to the next section only
    case = Scenario.from_toml_text(text).build()
    res = balsi.simulate(case)
    anim = animate(res, case)
    assert not anim.data["ghost_constant"]
    ghost = f64(anim.data["ghost"], 1)
    t = np.array(anim.data["t"])
    q_des = 1.0 + 0.4 * np.sin(2.0 * t)  # the reference, written out
    assert np.allclose(ghost[:, 0, :, 0], np.column_stack((np.sin(q_des), 0 * t, -np.cos(q_des))), atol=1e-9)
    assert "(moving)" in anim.html


def test_run_without_identifier(tmp_path: Path) -> None:
    d = tmp_path / "fixed"
    assert main(["run", "pendulum", "--out", str(d), "--no-figures", "--quiet", "--no-identifier",
                 "--set", "simulation.horizon=1"]) == 0
    assert main(["animate", str(d), "--quiet", "--fps", "12", "--out", str(tmp_path / "x.html")]) == 0
    data = page_data(tmp_path / "x.html")
    assert data["events"] == [] and len(data["t"]) == 13
    assert "without identifier" in (tmp_path / "x.html").read_text(encoding="utf-8")


def test_sample_rows_keeps_events_and_thins() -> None:
    t = np.concatenate((np.linspace(0, 1, 1001), [0.5004]))
    t.sort()
    marks = np.isclose(t, 0.5004)
    rows = sample_rows(t, marks, fps=20)
    assert len(rows) == 22 and np.flatnonzero(marks)[0] in rows
    assert np.allclose(np.diff(t[rows][t[rows] != 0.5004]), 0.05, atol=1e-3)
    with pytest.raises(InvalidArgumentError, match="fps: expected a positive number"):
        sample_rows(t, marks, fps=0)


def test_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(InvalidArgumentError, match="RUN_DIR: expected a folder written by 'balsi run --out'"):
        animate(tmp_path)
    case = balsi.load_scenario("pendulum").replace("simulation.horizon", 0.2).build()
    with pytest.raises(InvalidArgumentError, match="source: expected a run folder, or a balsi.simulate result"):
        animate(balsi.simulate(case))
    assert main(["animate", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert "balsi animate: error: RUN_DIR: expected a folder written by 'balsi run --out', got" in err
    assert main(["animate", str(tmp_path), "--fps", "0"]) == 2
    assert "balsi animate: error: --fps: expected a positive number" in capsys.readouterr().err
    assert not (tmp_path / "animation.html").exists()
    d = tmp_path / "run"
    assert main(["run", "pendulum", "--out", str(d), "--no-figures", "--quiet", "--set", "simulation.horizon=0.3"]) == 0
    assert main(["animate", str(d), "--out", str(tmp_path / "missing" / "a.html")]) == 2
    assert "balsi animate: error: --out: expected a file in a writable folder, got" in capsys.readouterr().err
    assert not (tmp_path / "missing").exists()


def check_page_in_browser(page: Path, tmp: Path) -> None:
    alone = browser.isolated_copy(page, tmp / "alone")
    text = alone.read_text(encoding="utf-8")
    assert browser.external_references(text) == []
    attrs, log, requests = browser.open_page(alone)
    assert requests == []
    assert attrs.get("balsi-errors") == "0", log
    assert attrs.get("balsi-blocked") == "0", log
    assert browser.requests_in_log(log) == []
    assert int(attrs["balsi-pixels"]) > 2000  # the robot alone covers that much of the canvas
    shot = browser.screenshot(alone, tmp / "shot.png")
    view = shot[90:690, 20:750]  # the 3-D view at 1280 x 800
    robot = (view.mean(axis=2) < 0.55).sum()  # the links are darker than floor, grid and background
    assert robot > 2000


def test_the_browser_checks_see_a_leaky_page(tmp_path: Path) -> None:
    """The checks can fail: a page that loads an image and fetches a URL, and throws."""
    browser.chromium()
    page = tmp_path / "leaky.html"
    guard = (Path(balsi.__file__).parent / "plotting" / "assets" / "guard.js").read_text(encoding="utf-8")
    page.write_text(f'<!DOCTYPE html><html><head><script>{guard}</script></head><body>'
                    '<img src="http://example.invalid/x.png"><script>fetch("https://example.invalid/y")'
                    '.catch(() => {}); undefinedFunction();</script></body></html>', encoding="utf-8")
    attrs, log, requests = browser.open_page(page)
    assert sorted(requests) == ["http://example.invalid/x.png", "https://example.invalid/y"]
    assert attrs["balsi-errors"] != "0"
    assert browser.external_references(page.read_text(encoding="utf-8")) == ["http://example.invalid/x.png"]


def test_animation_page_in_headless_chromium(tmp_path: Path) -> None:
    browser.chromium()
    d = tmp_path / "run"
    assert main(["run", "pendulum", "--out", str(d), "--no-figures", "--quiet", "--set", "simulation.horizon=2"]) == 0
    assert main(["animate", str(d), "--quiet"]) == 0
    check_page_in_browser(d / "animation.html", tmp_path)


@pytest.mark.slow
def test_ur5_animation_in_headless_chromium(runs: dict[str, Path], tmp_path: Path) -> None:
    browser.chromium()
    check_page_in_browser(runs["ur5-payload"] / "animation.html", tmp_path)
    assert math.isfinite(page_data(runs["ur5-payload"] / "animation.html")["bounds"]["radius"])
