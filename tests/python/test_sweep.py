"""Sweeps: the Cartesian product on a local process pool and on a real Dask LocalCluster with
worker processes; finished points are read back, not rerun."""

import os

import distributed
import numpy as np
import pytest

import spherocyl
from spherocyl.sweep import points

BASE = dict(n=100, phi=0.45, rate=1e-2, transient=0.05, strain=0.1)


def test_points_are_the_cartesian_product():
    p = points({"mu": [0.0, 1.0], "phi": [0.4, 0.5, 0.6]})
    assert len(p) == 6 and p[0] == {"mu": 0.0, "phi": 0.4} and p[-1] == {"mu": 1.0, "phi": 0.6}
    with pytest.raises(ValueError, match="empty"):
        spherocyl.sweep({"mu": []})


def test_sweep_on_a_dask_cluster_and_restart(tmp_path):
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        table = spherocyl.sweep({"mu": [0.0, 1.0]}, out_dir=tmp_path, executor=client.get_executor(), **BASE)
        pids = client.run(os.getpid)
    assert len(pids) == 2 and os.getpid() not in pids.values()
    assert list(table["mu"]) == [0.0, 1.0]
    assert list(table["status"]) == ["ran", "ran"]
    assert (table["shear_stress"] > 0).all() and (table["shear_stress_error"] > 0).all()
    for _, row in table.iterrows():
        run = spherocyl.open(row["file"])
        assert run.complete and run.config["dynamics"]["mu"] == row["mu"]
        assert run.results["shear_stress"][0] == row["shear_stress"]
    # Friction raises the stress at this phi (same seed, same preparation).
    assert table["shear_stress"][1] > table["shear_stress"][0]
    # Restart on the default process pool: both points are read back.
    again = spherocyl.sweep({"mu": [0.0, 1.0]}, out_dir=tmp_path, max_workers=2, **BASE)
    assert list(again["status"]) == ["skipped", "skipped"]
    assert np.array_equal(again["shear_stress"].to_numpy(), table["shear_stress"].to_numpy())


def test_a_failed_point_is_reported_and_the_others_run(tmp_path):
    # At a shear rate of 1 these soft spheres overlap beyond the stability limit.
    table = spherocyl.sweep({"rate": [1e-2, 1.0]}, out_dir=tmp_path, max_workers=2, n=100, ar=0.0,
                            phi=0.62, transient=0.0, strain=5.0, shear__sample_interval=0.01)
    assert table["status"][0] == "ran"
    assert table["status"][1].startswith("failed") and "instability" in table["status"][1]
