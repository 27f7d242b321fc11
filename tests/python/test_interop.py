"""The run file in the tools of the field, tested with the real readers: OVITO (the XYZ export),
freud and MDAnalysis (the triclinic cell), pandas (the series).

Each check of a periodic reader is against an independent count: a brute-force Lees-Edwards
minimum image written here in numpy, and the engine's contacts of the snapshot.
"""

import pathlib
import subprocess

import numpy as np
import pytest

import spherocyl

N = 300


@pytest.fixture(scope="module")
def sphere_run(binary, tmp_path_factory):
    """A dense sheared sphere run (AR = 0): snapshots every 0.05 strain, samples every 0.02, so
    that some snapshots fall on a sample's step and some do not."""
    d = tmp_path_factory.mktemp("interop")
    out = d / "run.h5"
    subprocess.run(
        [str(binary), "shear", "--n", str(N), "--ar", "0", "--phi", "0.6", "--rate", "1e-2",
         "--transient", "0.1", "--strain", "0.6", "--set", "shear.sample_interval=0.02",
         "--set", "shear.snapshot_interval=0.05", "--out", str(out), "--quiet"],
        check=True,
    )
    return out


def lees_edwards_pairs(pos, lengths, offset, cutoff):
    """Pairs (i < j) of centres closer than ``cutoff`` under Lees-Edwards images, by brute
    force: the image of j one box up is shifted by ``offset`` in x."""
    lx, ly, lz = lengths
    d = pos[:, None, :] - pos[None, :, :]
    ny = np.round(d[..., 1] / ly)
    d[..., 1] -= ny * ly
    d[..., 0] -= ny * offset
    d[..., 0] -= lx * np.round(d[..., 0] / lx)
    d[..., 2] -= lz * np.round(d[..., 2] / lz)
    r = np.linalg.norm(d, axis=-1)
    i, j = np.nonzero(np.triu(r < cutoff, k=1))
    return set(zip(i.tolist(), j.tolist())), r


def test_cell_is_the_lees_edwards_lattice(sphere_run):
    run = spherocyl.open(sphere_run)
    tilts = []
    for k in range(run.snapshots):
        s = run.snapshot(k)
        lx, ly, lz = s.box
        a, b, c = s.cell
        np.testing.assert_array_equal(a, [lx, 0, 0])
        np.testing.assert_array_equal(c, [0, 0, lz])
        assert b[1] == ly and b[2] == 0 and -lx / 2 <= b[0] < lx / 2
        whole = (s.offset - b[0]) / lx
        assert abs(whole - round(whole)) < 1e-12
        tilts.append(b[0])
    assert np.count_nonzero(tilts) >= run.snapshots - 1


def test_freud_with_the_files_cell_finds_the_engines_contacts(sphere_run):
    import freud
    run = spherocyl.open(sphere_run)
    s = run.snapshot(-1)
    # freud's box is column vectors, centred on the origin: shift the positions by half a cell.
    fbox = freud.box.Box.from_matrix(s.cell.T)
    centre = 0.5 * s.cell.sum(axis=0)
    points = fbox.wrap(s.positions - centre)
    cutoff = 1.4  # the largest contact distance, big-big
    nlist = freud.locality.AABBQuery(fbox, points).query(
        points, {"r_max": cutoff, "exclude_ii": True}
    ).toNeighborList()
    found = {(min(i, j), max(i, j)) for i, j in zip(nlist.query_point_indices, nlist.point_indices)}
    brute, _ = lees_edwards_pairs(s.positions, s.box, s.offset, cutoff)
    assert found == brute and len(found) > N
    # The engine's contacts of the snapshot are the candidates closer than (D_i + D_j) / 2.
    engine = spherocyl.contact_classes(
        s.positions, s.quaternions, s.diameters, s.lengths, box=tuple(s.box), offset=s.offset
    )
    contacts = {(min(i, j), max(i, j)) for i, j in zip(engine["i"], engine["j"])}
    reach = 0.5 * (s.diameters[:, None] + s.diameters[None, :])
    touching = {
        (i, j)
        for i, j, r in zip(nlist.query_point_indices, nlist.point_indices, nlist.distances)
        if i < j and r < reach[i, j]
    }
    assert touching == contacts and len(contacts) > N / 2


def test_mdanalysis_universe_has_the_triclinic_cell_and_each_frames_own_data(sphere_run):
    from MDAnalysis.lib.distances import self_capped_distance

    run = spherocyl.open(sphere_run)
    u = spherocyl.universe(sphere_run)
    assert len(u.trajectory) == run.snapshots
    assert set(u.atoms.names) == {"small", "big"}
    np.testing.assert_allclose(u.atoms.radii, 0.5 * run.snapshot(0).diameters)
    series = run.series
    with_sample = without = 0
    for k, ts in enumerate(u.trajectory):
        s = run.snapshot(k)
        np.testing.assert_allclose(ts.triclinic_dimensions, s.cell, atol=1e-5)
        np.testing.assert_allclose(ts.positions, s.positions, rtol=1e-6)
        np.testing.assert_allclose(ts.velocities, s.velocities, rtol=1e-6)
        assert ts.data["step"] == s.step and ts.time == pytest.approx(s.time)
        hit = np.nonzero(series["step"] == s.step)[0]
        if len(hit):
            with_sample += 1
            assert ts.data["shear_stress"] == series["shear_stress"][hit[0]]
            np.testing.assert_array_equal(ts.data["pressure_tensor"], series["pressure_tensor"][hit[0]])
        else:
            without += 1
            assert "shear_stress" not in ts.data
        # MDAnalysis' own neighbour search with the cell: the Lees-Edwards pairs.
        pairs, _ = self_capped_distance(ts.positions, 1.2, box=ts.dimensions)
        found = {(min(i, j), max(i, j)) for i, j in pairs}
        brute, r = lees_edwards_pairs(s.positions.astype(np.float32).astype(np.float64), s.box, s.offset, 1.2)
        # float32 positions: pairs within rounding of the cutoff may go either way.
        unsure = {(i, j) for i, j in found ^ brute if abs(r[i, j] - 1.2) < 1e-4}
        assert found ^ brute == unsure
    assert with_sample and without, (with_sample, without)
    # Random access, a copy and a pickled Universe (MDAnalysis' parallel analyses) keep each
    # frame's own data; dt is the snapshot interval.
    import pickle

    times = [run.snapshot(k).time for k in range(run.snapshots)]
    assert u.trajectory.dt == pytest.approx(times[1] - times[0])
    for v in (u, u.copy(), pickle.loads(pickle.dumps(u))):
        for k in (3, 0, run.snapshots - 1):
            ts = v.trajectory[k]
            assert ts.data["step"] == run.snapshot(k).step and ts.time == pytest.approx(times[k])


def test_ovito_imports_the_export_with_every_particle_in_its_cell(sphere_run, binary, tmp_path):
    import ovito.io as ovito_io
    xyz = tmp_path / "run.xyz"
    subprocess.run([str(binary), "export", str(sphere_run), "--out", str(xyz)], check=True)
    run = spherocyl.open(sphere_run)
    pipeline = ovito_io.import_file(str(xyz))
    assert pipeline.source.num_frames == run.snapshots
    for k in range(run.snapshots):
        data = pipeline.compute(k)
        s = run.snapshot(k)
        m = np.asarray(data.cell[...])
        np.testing.assert_allclose(m[:, :3].T, s.cell, rtol=1e-12)
        pos = np.asarray(data.particles.positions[...])
        frac = np.linalg.solve(m[:, :3], (pos - m[:, 3]).T).T
        assert np.all(frac >= 0) and np.all(frac < 1), f"frame {k}: {frac.min()}, {frac.max()}"
        names = {t.name for t in data.particles.particle_types.types}
        assert names == {"small", "big"}
        # OVITO took no element radius: the shape column sets the size.
        shape = np.asarray(data.particles["Aspherical Shape"][...])
        np.testing.assert_allclose(shape[:, 0], 0.5 * s.diameters)


def test_series_frame_names_tensor_components(sphere_run):
    run = spherocyl.open(sphere_run)
    df = run.series_frame()
    assert list(df.columns[:3]) == ["step", "time", "strain"]
    assert len(df) == len(run.series["step"])
    t = run.series["pressure_tensor"]
    np.testing.assert_array_equal(df["pressure_tensor_xy"], t[:, 0, 1])
    np.testing.assert_array_equal(df["pressure_tensor_yx"], t[:, 1, 0])
    np.testing.assert_array_equal(df["shear_stress"], run.series["shear_stress"])
    assert not any(c == "pressure_tensor" for c in df.columns)


def test_files_of_the_earlier_layout_read_and_export_with_the_same_cell(sphere_run, binary, tmp_path):
    import h5py

    old = tmp_path / "old.h5"
    old.write_bytes(pathlib.Path(sphere_run).read_bytes())
    with h5py.File(old, "r+") as f:
        g = f["particles/all/box/edges"]
        cells = g["value"][...]
        del g["value"]
        g["value"] = np.diagonal(cells, axis1=1, axis2=2).copy()
    new_run, old_run = spherocyl.open(sphere_run), spherocyl.open(old)
    for k in range(new_run.snapshots):
        np.testing.assert_array_equal(old_run.snapshot(k).cell, new_run.snapshot(k).cell)
        np.testing.assert_array_equal(old_run.snapshot(k).box, new_run.snapshot(k).box)
    a, b = tmp_path / "a.xyz", tmp_path / "b.xyz"
    subprocess.run([str(binary), "export", str(sphere_run), "--out", str(a)], check=True)
    subprocess.run([str(binary), "export", str(old), "--out", str(b)], check=True)
    assert a.read_text() == b.read_text()


def test_ovito_reads_the_lammps_dump_as_the_run_file_holds_it(sphere_run, binary, tmp_path):
    """The LAMMPS dump export in OVITO: the same cell, every particle inside it at the
    position the XYZ export gives, velocities, orientations, radii and the spherocylinder
    shape (OVITO halves LAMMPS' shape columns); the command line and Python write the same."""
    from ovito.io import import_file

    run = spherocyl.open(sphere_run)
    dump = tmp_path / "run.dump"
    assert run.export_lammps(dump) == run.snapshots
    cli = tmp_path / "cli.dump"
    subprocess.run([str(binary), "export", str(sphere_run), "--format", "lammps", "--out", str(cli)], check=True)
    assert cli.read_bytes() == dump.read_bytes()
    xyz = tmp_path / "run.xyz"
    run.export_xyz(xyz)
    from_dump, from_xyz = import_file(str(dump)), import_file(str(xyz))
    assert from_dump.source.num_frames == run.snapshots
    for k in (0, run.snapshots - 1):
        d, x = from_dump.compute(k), from_xyz.compute(k)
        s = run.snapshot(k)
        assert d.attributes["Timestep"] == s.step
        assert np.allclose(np.asarray(d.cell[:, :3]).T, s.cell, atol=1e-9)
        pos = np.asarray(d.particles.positions)
        assert np.allclose(pos, np.asarray(x.particles.positions), atol=1e-9)
        assert np.array_equal(np.asarray(d.particles["Particle Identifier"]), np.arange(1, N + 1))
        assert np.array_equal(np.asarray(d.particles["Particle Type"]), s.species + 1)
        assert np.allclose(np.asarray(d.particles.velocities), s.velocities, atol=1e-9)
        q = np.asarray(d.particles["Orientation"])  # OVITO's order x, y, z, w
        assert np.allclose(q[:, [3, 0, 1, 2]], s.quaternions, atol=1e-12)
        assert np.allclose(np.asarray(d.particles["Radius"]), 0.5 * s.diameters)
        shape = np.asarray(d.particles["Aspherical Shape"])
        assert np.allclose(shape, np.stack([0.5 * s.diameters, 0.5 * s.diameters, s.lengths], axis=1))
        assert np.allclose(shape, np.asarray(x.particles["Aspherical Shape"]))
