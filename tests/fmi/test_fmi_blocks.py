"""FMUs as blocks (ME and CS) on FMUs that are not the arm: a bouncing ball with state
events (analytic impact times) and a linear system with a time event (matrix exponentials)."""

from __future__ import annotations

import copy
import os

import control as ct
import numpy as np
import pytest
from scipy.linalg import expm

import balsi
from balsi.core import FMUError, InvalidArgumentError
from balsi.fmi import CoSimulationBlock, FMUImportWarning, ModelExchangeBlock, load

from support.fmi_fixtures import VERSIONS, comm_samples, fmus  # noqa: F401 - pytest fixture

G, E, H0 = 9.81, 0.7, 1.0
V_MIN = 0.01


def impact_times(n: int) -> np.ndarray:
    """Analytic impact times of the ball dropped from H0 at rest."""
    t, v, out = np.sqrt(2 * H0 / G), np.sqrt(2 * G * H0), []
    for _ in range(n):
        out.append(t)
        v *= E
        t += 2 * v / G
    return np.array(out)


def n_impacts() -> int:
    """Impacts before the rebound speed drops below v_min (then the ball rests)."""
    v, k = np.sqrt(2 * G * H0), 0
    while True:
        k += 1
        v *= E
        if v < V_MIN:
            return k


def ball_height(t: np.ndarray) -> np.ndarray:
    times = impact_times(n_impacts())
    v0 = np.sqrt(2 * G * H0) * E ** np.arange(1, times.size + 1)
    out = np.where(t < times[0], H0 - 0.5 * G * t**2, 0.0)
    for k in range(times.size - 1):
        s = t - times[k]
        inside = (t >= times[k]) & (t < times[k + 1])
        out = np.where(inside, v0[k] * s - 0.5 * G * s**2, out)
    return np.where(t >= times[-1], 0.0, out)


@pytest.mark.parametrize("v", VERSIONS)
def test_model_exchange_ball_bounces_at_the_analytic_times(fmus, v):
    with load(fmus.path("BouncingBall", v), "me") as ball:
        assert isinstance(ball, ModelExchangeBlock)
        assert ball.state_labels == ["h", "v"]
        assert ball.output_labels == ["h", "v", "impacts", "t_impact"]
        assert [e.kind for e in ball.events] == ["fmu_state", "fmu_time", "fmu_terminate"]
        res = balsi.simulate(ball, None, 3.0)
    hits = res.events.filter(kind="fmu_state")
    assert len(hits) == n_impacts() == 18
    assert np.allclose(hits.times, impact_times(len(hits)), rtol=0, atol=1e-9)
    assert res.output("impacts")[-1] == 18 and res.output("t_impact")[-1] == pytest.approx(hits.times[-1], abs=1e-12)
    after = hits[0]  # x- and x+ recorded at the event: the velocity is reversed and scaled by e
    assert after.x_after[1] == pytest.approx(-E * after.x_before[1], rel=1e-12)
    assert res.x[0, -1] == 0.0 and res.x[1, -1] == 0.0  # at rest on the floor


@pytest.mark.parametrize("v", VERSIONS)
def test_co_simulation_ball_locates_impacts_inside_the_steps(fmus, v):
    h = 0.01
    with load(fmus.path("BouncingBall", v), "cs", step=h) as ball:
        assert isinstance(ball, CoSimulationBlock)
        outputs = ["h", "v", "impacts", "t_impact"]  # held, then at the end of the last step
        assert ball.state_labels == outputs + [f"end[{n}]" for n in outputs] + ["comm_t0", "comm_count"]
        assert ball.output_labels == outputs and ball.held_inputs == {} and ball.interpolated == {}
        res = balsi.simulate(ball, None, 3.0)
    tk = np.arange(0.0, 3.0 + h / 2, h)
    Y = comm_samples(res, tk, ["h", "impacts", "t_impact"])
    assert np.max(np.abs(Y[0] - ball_height(tk))) <= 1e-9  # RK4 is exact on the parabolas
    assert Y[1, -1] == n_impacts()
    located = np.unique(Y[2][Y[2] > 0])  # late bounces are shorter than h: some share a step
    exact = impact_times(n_impacts())
    assert located.size >= 12
    assert np.all(np.min(np.abs(located[:, None] - exact[None, :]), axis=1) <= 1e-10)


# -- the linear system ------------------------------------------------------------------

A = np.array([[0.0, 1.0], [-4.0, -0.8]])
B = np.array([0.0, 1.0])
C, D, T_STEP, W_STEP = np.array([1.0, 0.0]), 0.5, 1.5, 2.0
X0 = np.array([0.3, -0.2])


def propagate(x: np.ndarray, dt: float, forcing: float) -> np.ndarray:
    """x(dt) of x' = A x + B f with f constant (augmented matrix exponential)."""
    M = np.zeros((3, 3))
    M[:2, :2], M[:2, 2] = A, B * forcing
    Ed = expm(M * dt)
    return Ed[:2, :2] @ x + Ed[:2, 2]


@pytest.mark.parametrize("v", VERSIONS)
def test_model_exchange_linear_system_with_time_event(fmus, v):
    u0 = 0.7
    start = {"x1": X0[0], "x2": X0[1]}
    with load(fmus.path("LinearSystem", v), "me", start_values=start) as sys:
        assert sys.feedthrough is True and sys.fmu_feedthrough is True  # y = C x + D u
        t = np.linspace(0.0, 5.0, 51)
        res = balsi.simulate(sys, None, 5.0, inputs=[u0], t_eval=t, rtol=1e-11, atol=1e-12)
        again = balsi.simulate(sys, None, 5.0, inputs=[u0], t_eval=t, rtol=1e-11, atol=1e-12)
    assert [(e.t, e.kind) for e in res.events] == [(T_STEP, "fmu_time")]
    assert np.array_equal(res.x, again.x)  # the initializer re-initialises the FMU
    _, first = np.unique(res.t, return_index=True)
    for k in first:
        tt = res.t[k]
        x = propagate(X0, tt, u0) if tt <= T_STEP else propagate(propagate(X0, T_STEP, u0), tt - T_STEP, u0 + W_STEP)
        assert np.allclose(res.x[:, k], x, rtol=0, atol=1e-9)
        assert res.output("y")[k] == pytest.approx(C @ res.x[:, k] + D * u0, abs=1e-12)
    w = res.output("w")
    assert w[0] == 0.0 and w[-1] == W_STEP


@pytest.mark.parametrize("v", VERSIONS)
def test_co_simulation_holds_inputs_between_communication_points(fmus, v):
    """y at t_k against the exact zero-order-hold discretisation of the linear system,
    with the time event inside a step and the feedthrough D u(t_k) at the same instant."""
    h = 0.05
    u = lambda t: [np.sin(3.0 * t)]  # noqa: E731
    with load(fmus.path("LinearSystem", v), "cs", step=h, start_values={"x1": X0[0], "x2": X0[1]}) as sys:
        res = balsi.simulate(sys, None, 5.0, inputs=u)
    tk = np.arange(0.0, 5.0 + h / 2, h)
    x, ys = X0.copy(), []
    for a, b in zip(tk, np.append(tk[1:], np.inf)):
        ys.append(C @ x + D * u(a)[0])
        if np.isinf(b):
            break
        uk = u(a)[0]
        if a < T_STEP < b:
            x = propagate(propagate(x, T_STEP - a, uk), b - T_STEP, uk + W_STEP)
        else:
            x = propagate(x, h, uk + (W_STEP if a >= T_STEP - 1e-12 else 0.0))
    got = comm_samples(res, tk, ["y"])[0]
    assert np.max(np.abs(got - np.array(ys))) <= 1e-10


def test_blocks_work_inside_a_python_control_diagram(fmus):
    """A Python source drives the FMU block by signal name; deep copies share the instance."""
    with load(fmus.path("LinearSystem", "2.0"), "me", name="plant", start_values={"x1": 0.3, "x2": -0.2}) as sys:
        src = ct.nlsys(None, lambda t, x, u, p: [0.7], inputs=0, outputs=["u"], name="src")
        loop = ct.interconnect([src, sys], inputs=[], outputs=["y"], check_unused=False)
        res = balsi.simulate(loop, None, 2.0, t_eval=[0.0, 1.0, 2.0], rtol=1e-11, atol=1e-12)
        assert res.output("y")[-1] == pytest.approx(C @ propagate(propagate(X0, 1.5, 0.7), 0.5, 2.7) + D * 0.7,
                                                    abs=1e-9)
        dup = copy.deepcopy(sys)
        assert dup.instance is sys.instance and dup.default_state is not sys.default_state


def test_initial_state_from_x0_and_set_initial_state(fmus):
    with load(fmus.path("LinearSystem", "3.0"), "me") as sys:
        assert np.array_equal(sys.default_state, [0.0, 0.0])
        res = balsi.simulate(sys, [1.0, 0.0], 0.5, inputs=[0.0], t_eval=[0.0, 0.5], rtol=1e-11, atol=1e-12)
        assert np.allclose(res.x[:, -1], propagate(np.array([1.0, 0.0]), 0.5, 0.0), atol=1e-9)
        sys.set_initial_state({"x1": -1.0})
        assert np.array_equal(sys.default_state, [-1.0, 0.0])
    with load(fmus.path("BouncingBall", "2.0"), "cs", step=0.1) as ball:
        ball.set_initial_state({"h": 2.0})
        assert ball.default_state[0] == 2.0 and ball.start_values == {"h": 2.0}


def test_closing_removes_the_extraction_folder_and_blocks_further_use(fmus, tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    block = load(fmus.path("BouncingBall", "3.0"), "me", workdir=work)
    folder = block.extraction_folder
    assert os.path.isdir(folder) and os.path.dirname(folder) == str(work)
    block.close()
    block.close()  # idempotent
    assert not os.listdir(work) and block.closed
    with pytest.raises(FMUError, match="has been closed"):
        balsi.simulate(block, None, 0.1)
    with load(fmus.path("LinearSystem", "2.0"), "cs", step=0.1, workdir=work):
        assert len(os.listdir(work)) == 1
    assert not os.listdir(work)


def test_load_rejects_bad_arguments_with_named_errors(fmus, tmp_path):
    ball = fmus.path("BouncingBall", "2.0")
    work = tmp_path / "work"
    work.mkdir()
    cases = [
        (dict(interface="model-exchange"), InvalidArgumentError, "interface must be 'me'"),
        (dict(interface="me", step=0.1), InvalidArgumentError, "applies to interface='cs' only"),
        (dict(interface="cs", step=-1.0), InvalidArgumentError, "step must be a positive"),
        (dict(interface="me", tolerance=0.0), InvalidArgumentError, "tolerance"),
        (dict(interface="cs", step=0.1, priorities=(5, 1)), InvalidArgumentError, "priorities"),
        (dict(interface="me", start_values={"mass": 1.0}), InvalidArgumentError, "no variable 'mass'"),
        (dict(interface="me", start_values={"der(h)": 1.0}), InvalidArgumentError, "cannot be given a start value"),
        (dict(interface="me", start_values={"e": "high"}), InvalidArgumentError, "'e' needs a number"),
        (dict(interface="me", start_values={"e": 2.0}), FMUError, "need g > 0, 0 <= e <= 1"),
        (dict(interface="me", colour="red"), TypeError, "colour"),
    ]
    for kwargs, exc, message in cases:
        with pytest.raises(exc, match=message):
            load(ball, workdir=work, **kwargs)
        assert not os.listdir(work), kwargs  # cleaned up on every error path


def test_a_failing_fmu_call_is_an_fmu_error_with_its_messages(fmus):
    with load(fmus.path("BouncingBall", "3.0"), "me") as ball:
        with pytest.raises(InvalidArgumentError, match="cannot be given a start value"):
            ball.set_start_values({"impacts": 3})
        ch = ball.instance.channel(["z_floor"])
        with pytest.raises(FMUError, match="z_floor cannot be set"):
            ch.set([1.0])


@pytest.mark.parametrize("v", VERSIONS)
def test_fmu_without_states_with_integer_signals_and_time_events(fmus, v):
    """Counter: no continuous states, y = 2 u, count += k at t = 0.25, 0.5, ...; k is an
    Integer input (not driven: it keeps its start value 1), count an Integer output."""
    path = fmus.path("Counter", v)
    with pytest.warns(FMUImportWarning, match=r"inputs \['k'\] are not scalar reals"):
        me = load(path, "me", start_values={"k": 3})
    with me:
        assert (me.nstates, me.input_labels, me.output_labels, me.feedthrough) == (0, ["u"], ["y", "count"], True)
        res = balsi.simulate(me, None, 1.0, inputs=[0.3])
    assert [(e.t, e.kind) for e in res.events] == [(0.25, "fmu_time"), (0.5, "fmu_time"), (0.75, "fmu_time"),
                                                   (1.0, "fmu_time")]
    assert res.output("y")[-1] == pytest.approx(0.6) and res.output("count")[-1] == 12
    with pytest.warns(FMUImportWarning):
        cs = load(path, "cs", step=0.1)
    with cs:
        res = balsi.simulate(cs, None, 1.0, inputs=lambda t: [t])
    tk = np.round(np.arange(0.0, 1.05, 0.1), 12)
    Y = comm_samples(res, tk, ["y", "count"])
    assert np.allclose(Y[0], 2.0 * tk, atol=1e-12)  # y(t_k) = 2 u(t_k): feedthrough at t_k
    assert np.array_equal(Y[1], np.floor(tk / 0.25 + 1e-9))


def test_dotted_modelica_names_become_valid_signals_and_can_be_renamed(fmus, tmp_path):
    """python-control forbids '.' in signal names: 'ctrl.y' becomes 'ctrl_y', or any name by rename."""
    import zipfile

    src = fmus.path("LinearSystem", "2.0")
    dotted = tmp_path / "dotted.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dotted, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                data = data.replace(b'name="y"', b'name="plant.out.y"').replace(b'name="u"', b'name="plant.u"')
            zout.writestr(info, data)
    with load(dotted, "me", start_values={"x1": 0.3, "x2": -0.2}) as sys:
        assert sys.input_labels == ["plant_u"] and sys.output_labels[0] == "plant_out_y"
        assert sys.signal_map["plant_out_y"] == "plant.out.y"
        res = balsi.simulate(sys, None, 1.0, inputs=[0.7], t_eval=[0.0, 1.0], rtol=1e-11, atol=1e-12)
        assert res.output("plant_out_y")[-1] == pytest.approx(C @ propagate(X0, 1.0, 0.7) + D * 0.7, abs=1e-9)
    with load(dotted, "cs", step=0.1, rename={"plant.out.y": "y", "plant.u": "u"}) as sys:
        assert sys.input_labels == ["u"] and sys.output_labels[0] == "y"
    with pytest.raises(InvalidArgumentError, match="not unique after renaming"):
        load(dotted, "me", rename={"plant.out.y": "w"})
    with pytest.raises(InvalidArgumentError, match="rename: .* has no variables \\['nope'\\]"):
        load(dotted, "me", rename={"nope": "x"})
    with pytest.raises(InvalidArgumentError, match="needs an integer"), pytest.warns(FMUImportWarning):
        load(fmus.path("Counter", "2.0"), "me", start_values={"k": 1.5})
