"""The GPU backend from Python (lavapipe in CI): a Simulation follows the CPU one, a shear run
writes the same kind of file, a sweep runs as one batched ensemble."""

import numpy as np
import pytest

import spherocyl


@pytest.fixture(scope="module")
def system():
    return spherocyl.System.random(n=150, ar=1.0, phi=0.5, seed=4)


def test_a_gpu_simulation_follows_the_cpu_one(system):
    cpu = spherocyl.Simulation(system, mu=1.0, shear_rate=1e-2)
    gpu = spherocyl.Simulation(system, mu=1.0, shear_rate=1e-2, backend="gpu")
    a = cpu.run(steps=300, sample_every=100, progress=False)
    b = gpu.run(steps=300, sample_every=100, progress=False)
    assert np.array_equal(a["step"], b["step"])
    np.testing.assert_allclose(b["shear_stress"], a["shear_stress"], rtol=1e-9)
    np.testing.assert_allclose(b["s2"], a["s2"], rtol=1e-9)
    np.testing.assert_allclose(b["fabric_tensor"], a["fabric_tensor"], rtol=0, atol=1e-9)
    # The state read back from the device.
    assert np.abs(gpu.positions - cpu.positions).max() < 1e-9
    assert gpu.step == cpu.step == 300
    assert gpu.stress()["shear_stress"] == pytest.approx(cpu.stress()["shear_stress"], rel=1e-9)
    with pytest.raises(spherocyl.SimulationError, match="backend"):
        gpu.contacts()


def test_backend_and_precision_are_checked_by_name(system):
    with pytest.raises(ValueError, match="precision"):
        spherocyl.Simulation(system, backend="gpu", precision="f16")
    with pytest.raises(ValueError, match="backend"):
        spherocyl.shear(n=100, backend="tpu", out="never.h5")
    with pytest.raises(spherocyl.InvalidParameterError, match="CPU backend"):
        spherocyl.runs._run("compress", None, True, {"n": 100}, "gpu", "f64")


def test_a_gpu_shear_run_and_a_batched_sweep(tmp_path):
    keys = dict(n=100, phi=0.45, rate=1e-2, transient=0.05, strain=0.15)
    run = spherocyl.shear(backend="gpu", out=tmp_path / "one.h5", **keys)
    assert run.complete and run.results["shear_stress"][0] > 0
    table = spherocyl.sweep({"mu": [0.0, 1.0]}, out_dir=tmp_path / "sw", backend="gpu", **keys)
    assert list(table["status"]) == ["ran", "ran"]
    # The mu = 1 point is the single run above, bit for bit (a batch does not change a system).
    one = spherocyl.open(table["file"][1])
    assert one.results["shear_stress"] == run.results["shear_stress"]
    again = spherocyl.sweep({"mu": [0.0, 1.0]}, out_dir=tmp_path / "sw", backend="gpu", **keys)
    assert list(again["status"]) == ["skipped", "skipped"]
