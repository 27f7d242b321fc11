"""The run file opens with h5py and with MDAnalysis' H5MD reader.

Runs a small shear run with the `spherocyl` binary (target/release/spherocyl, built by
`cargo test --release`; set SPHEROCYL_BIN to use another) and reads it back.
"""

import subprocess

import h5py
import MDAnalysis as mda
import numpy as np
import pytest

N = 120


@pytest.fixture(scope="module")
def run_file(binary, tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    out = d / "run.h5"
    subprocess.run(
        [str(binary), "shear", "--n", str(N), "--ar", "1.0", "--phi", "0.45", "--rate", "1e-2",
         "--transient", "0.1", "--strain", "0.3", "--set", "shear.sample_interval=0.02",
         "--set", "shear.snapshot_interval=0.1", "--out", str(out), "--quiet"],
        check=True,
    )
    return out


def test_h5py_reads_the_h5md_layout(run_file):
    with h5py.File(run_file, "r") as f:
        assert list(f["h5md"].attrs["version"]) == [1, 1]
        assert f["h5md/creator"].attrs["name"] == "spherocyl"
        assert "name" in f["h5md/author"].attrs
        box = f["particles/all/box"]
        assert box.attrs["dimension"] == 3
        assert [b.decode() if isinstance(b, bytes) else b for b in box.attrs["boundary"]] == ["periodic"] * 3
        pos = f["particles/all/position"]
        frames = pos["value"].shape[0]
        assert pos["value"].shape == (frames, N, 3)
        assert pos["step"].shape == (frames,) and pos["time"].shape == (frames,)
        assert f["particles/all/orientation/value"].shape == (frames, N, 4)
        q = f["particles/all/orientation/value"][...]
        np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)
        edges = f["particles/all/box/edges/value"][...]
        # The standard triclinic cell: rows a, b, c; the box lengths on the diagonal.
        assert edges.shape == (frames, 3, 3)
        lengths = np.diagonal(edges, axis1=1, axis2=2)
        # Positions lie in the box.
        p = pos["value"][...]
        assert np.all(p >= 0) and np.all(p < lengths[:, None, :])
        sigma = f["observables/shear_stress/value"][...]
        assert sigma.shape[0] >= frames and np.all(np.isfinite(sigma))
        assert f["observables/pressure_tensor/value"].shape[1:] == (3, 3)
        mean, err = f["results/shear_stress"][...]
        strain = f["observables/strain/value"][...]
        measured = sigma[strain > 0.1 + 1e-9]
        np.testing.assert_allclose(mean, measured.mean(), rtol=1e-12)
        assert err > 0
        assert f["results"].attrs["complete"] == 1
        config = f["parameters/config"][()]
        assert b"[system]" in (config if isinstance(config, bytes) else config.encode())


def test_mdanalysis_reads_the_trajectory(run_file):
    u = mda.Universe.empty(N, trajectory=False)
    # Reduced units: no unit attributes, so no conversion.
    u.load_new(str(run_file), format="H5MD", convert_units=False)
    with h5py.File(run_file, "r") as f:
        pos = f["particles/all/position/value"][...]
        vel = f["particles/all/velocity/value"][...]
        edges = f["particles/all/box/edges/value"][...]
        steps = f["particles/all/position/step"][...]
    assert len(u.trajectory) == pos.shape[0]
    for k, ts in enumerate(u.trajectory):
        np.testing.assert_allclose(ts.positions, pos[k], rtol=1e-6)
        np.testing.assert_allclose(ts.velocities, vel[k], rtol=1e-6)
        np.testing.assert_allclose(ts.triclinic_dimensions, edges[k], atol=1e-5)
        assert ts.data["step"] == steps[k]
