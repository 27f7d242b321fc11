"""Sweeps: the engine's expansion, on a local process pool and on a real Dask LocalCluster with
worker processes; finished points are read back, not rerun, also across the command line and
Python."""

import os
import pathlib
import subprocess

import distributed
import numpy as np
import pandas as pd
import pytest

import spherocyl
from spherocyl.sweep import points, sweep_text

ROOT = pathlib.Path(__file__).resolve().parents[2]

BASE = dict(n=100, phi=0.45, rate=1e-2, transient=0.05, strain=0.1)


def test_points_are_the_engines_cartesian_product():
    p = points({"mu": [0.0, 1.0], "phi": [0.4, 0.5, 0.6]})
    assert len(p) == 6
    assert (p[0]["mu"], p[0]["phi"]) == (0.0, 0.4) and (p[1]["mu"], p[1]["phi"]) == (0.0, 0.5)
    assert (p[-1]["mu"], p[-1]["phi"]) == (1.0, 0.6)
    # every point carries the five keys the engine sweeps by name, from the base when not listed
    assert all((q["aspect_ratio"], q["shear_rate"], q["seed"]) == (1.0, 1e-3, 1) for q in p)
    # any other key is varied by its dotted name, after the named ones (the last fastest)
    v = points({"n": [100, 200], "mu": [0.0, 1.0]})
    assert [(q["mu"], q["system.n"]) for q in v] == [(0.0, 100), (0.0, 200), (1.0, 100), (1.0, 200)]
    with pytest.raises(ValueError, match="empty"):
        spherocyl.sweep({"mu": []})
    with pytest.raises(ValueError, match="output"):
        points({"out": ["a.h5"]})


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


def _binary() -> pathlib.Path:
    binary = pathlib.Path(os.environ.get("SPHEROCYL_BIN", ROOT / "target" / "release" / "spherocyl"))
    if not binary.exists():
        subprocess.run(["cargo", "build", "--release"], cwd=ROOT, check=True)
    return binary


def test_python_and_command_line_sweeps_share_their_points(tmp_path):
    grid = {"mu": [0.0, 1.0], "n": [60, 80]}
    keys = dict(phi=0.45, rate=1e-2, transient=0.02, strain=0.04)
    # The same grid from Python: the command line reads the sweep file of its points.
    (tmp_path / "sweep.toml").write_text(sweep_text(grid, out_dir="unused", **keys))
    out = tmp_path / "runs"
    # Half the points from the command line (a sweep of mu = 0 only) ...
    half = sweep_text({"mu": [0.0], "n": [60, 80]}, out_dir=str(out), **keys)
    (tmp_path / "half.toml").write_text(half)
    r = subprocess.run([_binary(), "sweep", "half.toml", "--quiet"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    cli_files = sorted(p.name for p in out.glob("*.h5"))
    assert len(cli_files) == 2 and all("_system.n" in f for f in cli_files)
    stamps = {f: (out / f).stat().st_mtime_ns for f in cli_files}
    # ... then the whole grid from Python: the command line's points are read back, not rerun.
    table = spherocyl.sweep(grid, out_dir=out, max_workers=2, **keys)
    by_file = {os.path.basename(f): s for f, s in zip(table["file"], table["status"])}
    assert sorted(by_file) == sorted(p.name for p in out.glob("*.h5")) and len(by_file) == 4
    assert all(by_file[f] == "skipped" for f in cli_files)
    assert sorted(by_file.values()) == ["ran", "ran", "skipped", "skipped"]
    assert all((out / f).stat().st_mtime_ns == stamps[f] for f in cli_files)
    # And back: the command line finds every point done.
    r = subprocess.run([_binary(), "sweep", "sweep.toml", "--out-dir", str(out)], cwd=tmp_path,
                       capture_output=True, text=True)
    assert r.returncode == 0 and r.stderr.count(": skipped") == 4, r.stderr
    # summary.csv and the Python table are one table: the same columns and values.
    csv = pd.read_csv(out / "summary.csv")
    assert list(csv.columns) == list(table.columns)
    assert list(csv["status"]) == ["skipped"] * 4
    assert np.array_equal(csv["shear_stress"].to_numpy(), table["shear_stress"].to_numpy())
    assert list(csv["system.n"]) == list(table["system.n"]) == [60, 80, 60, 80]
    assert set(spherocyl.io.SCHEMA["summary_results"]) <= set(csv.columns)


def test_a_sweep_after_a_run_in_the_same_process_finishes(tmp_path):
    """The default pool's workers do not fork a process whose engine has started its threads
    (a forked worker would wait forever for the parent's thread pool)."""
    import subprocess
    import sys

    code = (
        "import spherocyl\n"
        "sim = spherocyl.Simulation(spherocyl.System.random(n=600, ar=1.0, phi=0.5, seed=1), mu=1.0, shear_rate=1e-2)\n"
        "sim.run(steps=20, progress=False)\n"
        "spherocyl.shear(n=300, ar=0.0, phi=0.55, rate=1e-2, transient=0.01, strain=0.01, out='first.h5')\n"
        "t = spherocyl.sweep({'rate': [1e-2, 2e-2]}, out_dir='s', max_workers=2, n=300, ar=0.0, phi=0.55,\n"
        "                    transient=0.01, strain=0.01)\n"
        "assert list(t['status']) == ['ran', 'ran'], t['status']\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, timeout=240, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_killing_a_sweep_stops_its_workers_with_their_points_checkpointed(tmp_path):
    """SIGTERM to the process that runs a sweep (a pool does not forward it): the workers notice
    within seconds, checkpoint the points in progress and end, so that no orphan keeps their
    files locked against the next sweep."""
    import fcntl
    import signal
    import sys
    import time

    code = (
        "import spherocyl\n"
        "if __name__ == '__main__':\n"
        "    spherocyl.sweep({'seed': [1, 2]}, out_dir='s', max_workers=2, n=400, ar=0.0, phi=0.5,\n"
        "                    rate=1e-3, transient=0.0, strain=5.0)\n"
    )
    (tmp_path / "sweep_main.py").write_text(code)
    proc = subprocess.Popen([sys.executable, "sweep_main.py"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)

    def held(lock: pathlib.Path) -> bool:
        try:
            with open(lock) as f:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                return False
        except FileNotFoundError:
            return False
        except BlockingIOError:
            return True

    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            locks = sorted((tmp_path / "s").glob("*.h5.lock"))
            if len(locks) == 2 and all(held(p) for p in locks):
                break
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
            time.sleep(0.2)
        else:
            pytest.fail("the two points never started")
        time.sleep(2.0)  # both past their preparation, stepping
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 20
        while any(held(p) for p in locks) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not any(held(p) for p in locks), "a worker outlived its sweep"
    finally:
        if proc.poll() is None:
            proc.kill()
    for lock in locks:
        run = pathlib.Path(str(lock)[: -len(".lock")])
        # interrupted, not finished: the checkpoint is there for the next sweep to resume
        assert pathlib.Path(str(run) + ".checkpoint").exists(), sorted(p.name for p in run.parent.iterdir())
        assert not spherocyl.open(run).complete
