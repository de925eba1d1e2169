"""FMU in the loop: the paper case with the arm loaded from the plant FMUs."""

from __future__ import annotations

import json

import numpy as np
import pytest

import balsi
from balsi.cases import paper
from balsi.fmi import load

from support.fmi_fixtures import VERSIONS, fmus  # noqa: F401 - pytest fixture


@pytest.fixture(scope="module")
def python_run():
    return balsi.simulate(paper())


def identifier_events(res):
    return [e for e in res.events if e.block == "identifier"]


def theta_deviation(a, b) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.parametrize("v", VERSIONS)
def test_model_exchange_plant_reproduces_the_python_run(fmus, v, python_run):
    with load(fmus.path("TwoLinkArm", v), "me", name="arm") as arm:
        res = balsi.simulate(paper(plant=arm))
    ref, got = identifier_events(python_run), identifier_events(res)
    assert [e.info["kind"] for e in got] == [e.info["kind"] for e in ref] == ["trigger", "period", "period", "period"]
    for e, r in zip(got, ref):
        assert abs(e.t - r.t) <= 1e-6
        assert theta_deviation(e.info["theta_after"], r.info["theta_after"]) <= 1e-6
    assert np.max(np.abs(res.output("q1") - python_run.output("q1"))) <= 1e-6


def test_co_simulation_plant_deviation_shrinks_with_the_step(fmus, python_run):
    """Python identifier and controller with the CS arm: the controller and the identifier
    see the arm's outputs held over each step, so event times and estimates deviate by
    O(h) (measured: event times 3.5 h to 3.9 h late, estimates 0.9 h to 1.0 h relative, h in s)."""
    ref = identifier_events(python_run)[0]
    dev = {}
    for h in (0.02, 0.01):
        with load(fmus.path("TwoLinkArm", "2.0"), "cs", name="arm", step=h) as arm:
            res = balsi.simulate(paper(plant=arm, horizon=2.5))
        first = identifier_events(res)[0]
        assert first.info["kind"] == "trigger"
        dev[h] = (abs(first.t - ref.t), theta_deviation(first.info["theta_after"], ref.info["theta_after"]))
        assert dev[h][0] <= 5.0 * h and dev[h][1] <= 2.0 * h
    assert dev[0.01][0] < 0.7 * dev[0.02][0] and dev[0.01][1] < 0.7 * dev[0.02][1]


@pytest.mark.slow
def test_cli_paper_with_the_fmu_plant(fmus, tmp_path):
    from balsi.cli import main

    py, me, cs = tmp_path / "py", tmp_path / "me", tmp_path / "cs"
    assert main(["paper", "--out", str(py), "--no-figures", "--quiet"]) == 0
    assert main(["paper", "--out", str(me), "--no-figures", "--quiet",
                 "--plant", f"fmu:{fmus.path('TwoLinkArm', '3.0')}"]) == 0
    ref = json.loads((py / "summary.json").read_text())
    got = json.loads((me / "summary.json").read_text())
    assert [e["kind"] for e in got["events"]] == [e["kind"] for e in ref["events"]]
    for e, r in zip(got["events"], ref["events"]):
        assert abs(e["t"] - r["t"]) <= 1e-6
        assert np.allclose(e["theta_after"], r["theta_after"], rtol=1e-6, atol=1e-9)
    assert main(["paper", "--out", str(cs), "--no-figures", "--quiet", "--horizon", "2.5",
                 "--plant", f"fmu:{fmus.path('TwoLinkArm', '2.0')}", "--fmu-interface", "cs",
                 "--fmu-step", "0.02"]) == 0
    events = json.loads((cs / "summary.json").read_text())["events"]
    assert events and events[0]["kind"] == "trigger"
    assert abs(events[0]["t"] - ref["events"][0]["t"]) <= 0.1
