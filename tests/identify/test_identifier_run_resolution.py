"""An identifier built without ``resolution=`` takes its floor from the tolerances of each run.

The loops are built by hand, as docs/getting_started.md builds one, and compared with the
same loop built from its scenario (whose identifier gets the scenario's tolerances), with an
identifier told to assume exact integration (``Resolution()``), and with the trigger floor
V(δ) computed here from the tracking V's formula and :meth:`Resolution.signal_error`.
"""

from __future__ import annotations

import copy
import math

import control as ct
import numpy as np
import pytest

import balsi
from balsi.cases import paper_theta_hat0
from balsi.control import CertaintyEquivalenceController, ConstantReference, QuadraticMargin
from balsi.identify import BaLSIIdentifier, MomentumRegression, Resolution, run_resolution
from balsi.models import Pendulum, TwoLinkArm

HORIZON = 40.0
MARGIN = 0.05  # a small trigger margin: the regulation trigger keeps firing as e decays
W_P, W_V = 1.0, 2.5  # TrackingLyapunov's default weights: V = (w_p e_q² + w_v e_qd²) / 2


def _pendulum_loop(copied: bool = False, **identifier: object) -> tuple[ct.InterconnectedSystem, BaLSIIdentifier]:
    """The `pendulum` scenario's loop with margin 0.05, assembled from the blocks (with a
    copy of the identifier in the diagram if ``copied``)."""
    pend = Pendulum()
    ident = BaLSIIdentifier(MomentumRegression(pend), [0.3, 3.0], period=2.0, margin=QuadraticMargin(MARGIN),
                            **identifier)  # type: ignore[arg-type]
    blocks = [pend.plant(name="plant"), ConstantReference([math.pi / 2]),
              CertaintyEquivalenceController(pend, alpha=1.0, beta=1.0), copy.deepcopy(ident) if copied else ident]
    return ct.interconnect(blocks, inputs=[], outputs=["q1", "J_hat", "mgl_hat"]), ident


def _run(loop: ct.InterconnectedSystem, **options: object) -> balsi.HybridResponse:
    return balsi.simulate(loop, {"plant": [0.2, 0.0]}, HORIZON, t_eval=[0.0, HORIZON], **options)  # type: ignore[arg-type]


def _identifier_events(res: balsi.HybridResponse) -> list:
    return [ev for ev in res.events if ev.kind in ("trigger", "period")]


def _floor(rtol: float, atol: float, q: float, qd: float) -> float:
    """V at the signals' resolution δ = Resolution(rtol, atol).signal_error(|q|, |q̇|)."""
    dq, dqd = Resolution(rtol=rtol, atol=atol).signal_error(np.array([q, qd]), np.zeros(2))
    return 0.5 * (W_P * dq**2 + W_V * dqd**2)


def _check_floors(loop: ct.InterconnectedSystem, res: balsi.HybridResponse, rtol: float, atol: float) -> None:
    iq, iqd = loop.state_index["plant_q1"], loop.state_index["plant_qd1"]
    events = _identifier_events(res)
    assert events
    for ev in events:
        expected = _floor(rtol, atol, ev.x_before[iq], ev.x_before[iqd])
        assert ev.info["floor"] == pytest.approx(expected, rel=1e-12), (ev.t, ev.kind)


def test_run_resolution_takes_the_tolerances_and_the_loosest_entry() -> None:
    assert run_resolution(1e-9, 1e-11) == Resolution(rtol=1e-9, atol=1e-11)
    # per-state tolerances: the loosest bounds the error of every signal the identifier reads
    assert run_resolution((1e-9, 1e-7), [1e-11, 1e-8, 0.0]) == Resolution(rtol=1e-7, atol=1e-8)
    noisy = run_resolution(1e-6, 1e-8, noise={"q1": 1e-4}, noise_time=0.25)
    assert (noisy.rtol, noisy.atol, dict(noisy.noise), noisy.noise_time) == (1e-6, 1e-8, {"q1": 1e-4}, 0.25)


@pytest.mark.parametrize(("rtol", "atol", "name"), [
    (-1e-9, 1e-11, "rtol"), (1e-9, math.nan, "atol"), ((), 1e-11, "rtol"), (1e-9, [1e-11, -1.0], "atol"),
    ("tight", 1e-11, "rtol"), (1e-9, {"a": 1}, "atol"),
])
def test_run_resolution_refuses_bad_tolerances(rtol: object, atol: object, name: str) -> None:
    with pytest.raises(balsi.InvalidArgumentError, match=f"{name}: expected a finite non-negative number"):
        run_resolution(rtol, atol)


def test_direct_loop_fires_as_its_scenario_and_less_than_exact_integration() -> None:
    loop, ident = _pendulum_loop()
    assert ident.resolution is None  # no run yet
    res = _run(loop)
    assert ident.resolution == Resolution(rtol=1e-9, atol=1e-11)  # the simulator's default tolerances

    case = balsi.load_scenario("pendulum").replace("identifier.margin", MARGIN).replace(
        "simulation.horizon", HORIZON).build()
    ref = balsi.simulate(case, t_eval=[0.0, HORIZON])
    ours, theirs = _identifier_events(res), _identifier_events(ref)
    assert [(e.kind, e.info["rank"], e.info["changed"]) for e in ours] == \
        [(e.kind, e.info["rank"], e.info["changed"]) for e in theirs]
    np.testing.assert_allclose([e.t for e in ours], [e.t for e in theirs], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose([e.info["floor"] for e in ours], [e.info["floor"] for e in theirs], rtol=1e-12)

    exact_loop, _ = _pendulum_loop(resolution=Resolution())
    exact = _run(exact_loop)
    triggers = [e for e in ours if e.kind == "trigger"]
    exact_triggers = [e for e in _identifier_events(exact) if e.kind == "trigger"]
    # Measured: 10 triggers (29 events) with the run's tolerances, 26 (44) assuming exact
    # integration; both runs agree up to the 10th trigger (t = 14.99 s).
    # (the exact run's extra events come from round-off and integration error, so only their
    # number's order is asserted)
    assert len(triggers) == 10 and len(exact_triggers) >= 2 * len(triggers)
    np.testing.assert_allclose([e.t for e in exact_triggers[:10]], [e.t for e in triggers], rtol=1e-9)
    # From t = 21 s on, the exact run's triggers rise from thresholds below what a run at
    # rtol 1e-9 resolves (V(δ) computed here): a rise of V smaller than that is integration
    # error, not the loop's motion. The run's own floor keeps every threshold above it.
    iq, iqd = loop.state_index["plant_q1"], loop.state_index["plant_qd1"]
    unresolved = [ev.t for ev in exact_triggers
                  if ev.info["threshold"] < _floor(1e-9, 1e-11, ev.x_before[iq], ev.x_before[iqd])]
    assert len(unresolved) >= 8 and min(unresolved) > 20.0
    for before, ev in zip(ours, ours[1:]):  # the threshold an event meets was set, with its floor, by the one before
        assert ev.info["threshold"] >= before.info["floor"]


def test_changed_decisions_do_not_fall_on_integration_error() -> None:
    """The paper's loop of docs/getting_started.md at rtol 1e-6, over 200 s."""
    arm = TwoLinkArm()

    def run(**identifier: object) -> list:
        blocks = [arm.plant(name="arm"), ConstantReference([-math.pi / 2, 0.0]),
                  CertaintyEquivalenceController(arm, alpha=1.0, beta=1.0),
                  BaLSIIdentifier(MomentumRegression(arm), paper_theta_hat0(), unknown=["a1", "a2", "a3", "a4"],
                                  period=5.0, **identifier)]  # type: ignore[arg-type]
        loop = ct.interconnect(blocks, inputs=[], outputs=["q1", "q2"])
        res = balsi.simulate(loop, {"arm": [0.0, math.pi / 6, -0.4, -0.1]}, 200.0, t_eval=[0.0, 200.0],
                             rtol=1e-6, atol=1e-8)
        return _identifier_events(res)

    ours, exact = run(), run(resolution=Resolution())
    sc = balsi.load_scenario("paper").replace("simulation.horizon", 200.0)
    case = sc.replace("simulation.rtol", 1e-6).replace("simulation.atol", 1e-8).build()
    theirs = _identifier_events(balsi.simulate(case, t_eval=[0.0, 200.0]))
    assert [(e.kind, e.info["changed"]) for e in ours] == [(e.kind, e.info["changed"]) for e in theirs]
    np.testing.assert_allclose([e.t for e in ours], [e.t for e in theirs], rtol=1e-12)
    true = arm.base_parameters()
    # Measured: 40 events, of which the first trigger alone changes θ̂ (to 4e-10 of θ); assuming
    # exact integration 38 "change" it, the 37 later ones by 4.5e-10 down to 1e-13, with θ̂
    # within 1e-9 of θ throughout: moves of the size of the integration error.
    assert len(ours) == 40 and [e.info["changed"] for e in ours].count(True) == 1
    assert ours[0].info["changed"] and np.linalg.norm(ours[-1].info["theta_after"] - true) < 1e-9
    later = [e for e in exact[1:] if e.info["changed"]]
    assert len(later) >= 30
    for ev in later:
        assert np.linalg.norm(ev.info["theta_after"] - ev.info["theta_before"]) < 1e-9
        assert np.linalg.norm(ev.info["theta_after"] - true) < 1e-9


@pytest.mark.parametrize("copied", [False, True])
def test_each_run_uses_its_own_tolerances(copied: bool) -> None:
    # a copy in the diagram (python-control copies duplicated blocks) runs the original's resets
    loop, ident = _pendulum_loop(copied)
    floors = {}
    for rtol, atol in ((1e-6, 1e-8), (1e-10, 1e-12)):
        res = _run(loop, rtol=rtol, atol=atol)
        assert ident.resolution == Resolution(rtol=rtol, atol=atol)
        _check_floors(loop, res, rtol, atol)
        floors[rtol] = min(e.info["floor"] for e in _identifier_events(res))
    # V(δ) with δ ≈ 10 rtol |q|: four decades of rtol are eight of the floor
    assert floors[1e-6] / floors[1e-10] == pytest.approx(1e8, rel=0.05)


def test_a_per_state_atol_is_taken_at_its_largest_entry() -> None:
    loop, ident = _pendulum_loop()
    atol = np.full(loop.nstates, 1e-12)
    atol[loop.state_index["plant_qd1"]] = 1e-9
    res = _run(loop, rtol=1e-8, atol=tuple(atol))
    assert ident.resolution == Resolution(rtol=1e-8, atol=1e-9)
    _check_floors(loop, res, 1e-8, 1e-9)


def test_a_given_resolution_is_kept_in_every_run() -> None:
    loop, ident = _pendulum_loop(resolution=Resolution())
    res = _run(loop, rtol=1e-6, atol=1e-8)
    assert ident.resolution == Resolution()  # exact integration, as asked
    _check_floors(loop, res, 0.0, 0.0)
    assert ident.resolution_at(1e-6, 1e-8) == Resolution()


def test_the_identifier_refuses_to_run_without_tolerances() -> None:
    _, ident = _pendulum_loop()
    u = np.zeros(ident.ninputs)
    with pytest.raises(balsi.InvalidArgumentError, match="resolution: expected the run's tolerances"):
        ident.initializer(0.0, ident.default_state, u, {})
    with pytest.raises(balsi.InvalidArgumentError, match="resolution: expected a Resolution or None"):
        _pendulum_loop(resolution=1e-9)


@pytest.mark.slow
def test_the_compiled_backend_tells_the_identifier_its_tolerances() -> None:
    loop, ident = _pendulum_loop()
    for rtol, atol in ((1e-6, 1e-8), (1e-10, 1e-12)):
        res = _run(loop, rtol=rtol, atol=atol, backend="compiled")
        assert res.stats["backend"] == "compiled"
        assert ident.resolution == Resolution(rtol=rtol, atol=atol)
        _check_floors(loop, res, rtol, atol)
