"""Sweeps on a Dask distributed LocalCluster give the same table as local processes."""

import math

import pytest

from balsi.analysis import DaskExecutor, RunSpec, SweepDesign, run_sweep

distributed = pytest.importorskip("distributed")

FAST = RunSpec(horizon=3.0, rtol=1e-8, atol=1e-10, output_step=0.05)


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cl:
        yield cl


@pytest.mark.slow
def test_sweep_on_local_cluster(cluster, tmp_path):
    design = SweepDesign(n=6, q0_spread=0.1, base=FAST)
    serial = run_sweep(design, tmp_path / "serial", executor="serial", progress=False, figures=False)
    with distributed.Client(cluster) as client:
        ex = DaskExecutor(client)
        assert ex.workers == 2
        on_dask = run_sweep(design, tmp_path / "client", executor=client, progress=False, figures=False)
        outcomes = sorted(ex.map_unordered(math.sqrt, [4.0, -1.0]), key=lambda o: o[0])
        assert outcomes[0][1] == 2.0 and isinstance(outcomes[1][2], ValueError)  # reported, not raised
    by_address = run_sweep(design, tmp_path / "address", executor=cluster.scheduler_address, progress=False,
                           figures=False)
    expected = (tmp_path / "serial" / "runs.csv").read_bytes()
    assert (tmp_path / "client" / "runs.csv").read_bytes() == expected
    assert (tmp_path / "address" / "runs.csv").read_bytes() == expected
    assert on_dask.n_executed == by_address.n_executed == serial.n_executed == 6


def test_bad_address_is_a_clear_error():
    from balsi.core import InvalidArgumentError

    with pytest.raises(InvalidArgumentError, match="client must be a distributed.Client"):
        DaskExecutor(42)
