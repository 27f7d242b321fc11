"""The contact network of every snapshot in the run file: the same contacts as an independent
evaluation of the snapshot's geometry, the sampled fabric tensor and coordination, the Coulomb
limit, P(f_n / <f_n>), and force chains as bonds in OVITO."""

import subprocess

import h5py
import numpy as np
import pytest

import spherocyl
from spherocyl import analysis as an
from spherocyl.interop import contact_bonds

N = 300
MU = 0.5


@pytest.fixture(scope="module")
def network_run(binary, tmp_path_factory):
    """Frictional spherocylinders (AR 1) sheared dense; a snapshot every 0.1 strain and a
    sample every 0.02, so every snapshot has a sample at its step."""
    out = tmp_path_factory.mktemp("contacts") / "run.h5"
    subprocess.run(
        [str(binary), "shear", "--n", str(N), "--ar", "1", "--phi", "0.6", "--mu", str(MU),
         "--rate", "1e-2", "--transient", "0.1", "--strain", "0.4",
         "--set", "shear.sample_interval=0.02", "--set", "shear.snapshot_interval=0.1",
         "--out", str(out), "--quiet"],
        check=True,
    )
    return out


def test_each_snapshot_holds_the_contacts_of_its_geometry(network_run):
    run = spherocyl.open(network_run)
    checked = 0
    for k in range(1, run.snapshots):
        s = run.snapshot(k)
        c = run.contacts(k)
        # An independent evaluation of the same positions and orientations (no velocities,
        # no histories): the same pairs, points, normals, overlaps and side/end classes.
        ref = spherocyl.contact_classes(s.positions, s.quaternions, s.diameters, s.lengths, tuple(s.box), s.offset)
        assert len(c["i"]) > N  # a dense, connected network
        assert np.array_equal(c["i"], ref["i"]) and np.array_equal(c["j"], ref["j"])
        assert np.all(c["i"] < c["j"])
        for name in ("point", "normal", "overlap", "branch"):
            assert np.allclose(c[name], ref[name], rtol=0, atol=1e-12), name
        for name in ("side_i", "side_j"):
            assert np.array_equal(c[name], ref[name]), name
        checked += 1
    assert checked == run.snapshots - 1


def test_the_network_gives_the_sampled_fabric_and_coordination(network_run):
    run = spherocyl.open(network_run)
    steps = list(run.series["step"])
    for k in range(run.snapshots):
        s, c = run.snapshot(k), run.contacts(k)
        row = steps.index(s.step)
        assert 2 * len(c["i"]) / N == pytest.approx(run.series["coordination_number"][row], rel=0, abs=1e-12)
        if len(c["i"]):
            f = an.fabric_tensor(c["normal"])
            assert np.allclose(f, run.series["fabric_tensor"][row], rtol=0, atol=1e-12)
            assert np.trace(f) == pytest.approx(1.0)


def test_contact_forces_respect_the_coulomb_limit(network_run):
    run = spherocyl.open(network_run)
    c = run.contacts(-1)
    fn = np.linalg.norm(c["normal_force"], axis=1)
    ft = np.linalg.norm(c["tangential_force"], axis=1)
    assert np.all(ft <= MU * fn * (1 + 1e-9) + 1e-15)
    assert c["sliding"].dtype == bool and c["sliding"].any()
    assert np.allclose(ft[c["sliding"]], MU * fn[c["sliding"]], rtol=1e-9, atol=1e-15)
    # Normal forces lie along the normal (repulsive for most contacts; the dashpot of a
    # fast-separating pair can make one attractive, MODEL.md's linear law).
    along = np.einsum("ij,ij->i", c["normal_force"], c["normal"])
    assert np.allclose(np.abs(along), fn, rtol=1e-9, atol=1e-15)
    assert np.mean(along > 0) > 0.8


def test_normal_force_distribution_is_a_density_of_the_scaled_forces(network_run):
    run = spherocyl.open(network_run)
    forces = np.concatenate([run.contacts(k)["normal_force"] for k in range(1, run.snapshots)])
    p = an.normal_force_distribution(forces, bins=40, x_max=20.0)
    width = p.x[1] - p.x[0]
    assert p.contacts == len(forces)
    assert np.sum(p.density) * width == pytest.approx(1.0, abs=1e-12)  # nothing beyond 20 <f>
    assert np.sum(p.x * p.density) * width == pytest.approx(1.0, abs=width)
    with pytest.raises(ValueError, match="no contact"):
        an.normal_force_distribution(np.zeros((0, 3)))


def test_ovito_draws_the_network_as_bonds_across_the_sheared_cell(network_run, tmp_path):
    from ovito.io import import_file

    run = spherocyl.open(network_run)
    xyz = tmp_path / "run.xyz"
    assert run.export_xyz(xyz) == run.snapshots
    pipeline = import_file(str(xyz))
    pipeline.modifiers.append(contact_bonds(run))
    crossing = 0
    for k in (1, run.snapshots - 1):
        data = pipeline.compute(k)
        c = run.contacts(k)
        bonds = data.particles.bonds
        assert bonds.count == len(c["i"])
        assert np.array_equal(np.asarray(bonds.topology), np.stack([c["i"], c["j"]], axis=1))
        # OVITO's bond vector from i to j's image is minus the engine's branch vector.
        pos = np.asarray(data.particles.positions)
        cell = np.asarray(data.cell[:, :3])
        image = np.asarray(bonds["Periodic Image"])
        vec = pos[c["j"]] + image @ cell.T - pos[c["i"]]
        assert np.allclose(vec, -c["branch"], atol=1e-6)  # the export's 10 digits
        crossing += int(np.any(image != 0, axis=1).sum())
        assert np.allclose(np.asarray(bonds["Normal Force"]), np.linalg.norm(c["normal_force"], axis=1))
    assert crossing > 0  # some bonds cross the cell, the sheared boundary among them


def test_files_without_a_network_are_refused_by_name(network_run, tmp_path):
    old = tmp_path / "old.h5"
    old.write_bytes(network_run.read_bytes())
    with h5py.File(old, "r+") as f:
        del f["contacts"]
    with pytest.raises(spherocyl.InvalidParameterError, match="no /contacts"):
        spherocyl.open(old).contacts(0)
