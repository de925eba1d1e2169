"""Sweeps on a Dask distributed LocalCluster give the same table as local processes."""

import math

import pytest

from balsi.analysis import DaskExecutor, LocalExecutor, SweepDesign, run_sweep
from balsi.cli.main import main
from balsi.scenario import load_scenario

distributed = pytest.importorskip("distributed")

FAST = load_scenario("pendulum").replace({"simulation.horizon": 3.0, "simulation.output_step": 0.05})
VARY = {"identifier.period": "values(1.0, 2.5)", "controller.alpha": "uniform(0.5, 2.0)"}


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cl:
        yield cl


@pytest.mark.slow
def test_sweep_on_local_cluster(cluster, tmp_path):
    design = SweepDesign(n=3, vary=VARY)
    with LocalExecutor(2) as ex:
        local = run_sweep(FAST, design, tmp_path / "local", executor=ex, progress=False, figures=False)
    with distributed.Client(cluster) as client:
        ex = DaskExecutor(client)
        assert ex.workers == 2
        on_dask = run_sweep(FAST, design, tmp_path / "client", executor=client, progress=False, figures=False)
        outcomes = sorted(ex.map_unordered(math.sqrt, [4.0, -1.0]), key=lambda o: o[0])
        assert outcomes[0][1] == 2.0 and isinstance(outcomes[1][2], ValueError)  # reported, not raised
    expected = (tmp_path / "local" / "runs.csv").read_bytes()
    assert (tmp_path / "client" / "runs.csv").read_bytes() == expected
    assert on_dask.n_executed == local.n_executed == 6 and (local.table["status"] == "ok").all()
    assert sorted(set(local.table["identifier.period"])) == [1.0, 2.5]


def test_cli_sweep_with_dask_equals_local_workers(cluster, tmp_path):
    """balsi sweep pendulum --vary identifier.period=… --vary controller.alpha=…: --dask and --workers 2 agree."""
    # the backend is pinned: auto chooses by the measured cost of the first run, which may fall either
    # side of its threshold in two sweeps, and the paths agree to the solver tolerance, not byte for byte
    args = ["sweep", "pendulum", "--n", "2", "--set", "simulation.horizon=3", "--set", "simulation.output_step=0.05",
            "--set", "simulation.backend=python", "--vary", f"identifier.period={VARY['identifier.period']}",
            "--vary", f"controller.alpha={VARY['controller.alpha']}", "--no-figures", "--quiet", "--no-progress"]
    assert main([*args, "--out", str(tmp_path / "w"), "--workers", "2"]) == 0
    assert main([*args, "--out", str(tmp_path / "d"), "--dask", cluster.scheduler_address]) == 0
    assert (tmp_path / "w" / "runs.csv").read_bytes() == (tmp_path / "d" / "runs.csv").read_bytes()


def test_bad_address_is_a_clear_error():
    from balsi.core import InvalidArgumentError

    with pytest.raises(InvalidArgumentError, match="client must be a distributed.Client"):
        DaskExecutor(42)
