"""The Python API: systems and simulations from arrays, state out as arrays, observables,
errors, GIL release, KeyboardInterrupt, and run files shared with the command line."""

import _thread
import os
import signal
import subprocess
import threading
import time

import numpy as np
import pytest

import spherocyl



@pytest.fixture(scope="module")
def system():
    return spherocyl.System.random(n=150, ar=1.0, phi=0.5, seed=3)


def test_random_system_by_fire_differs_from_the_damped_one():
    # The fast preparation: a quick compression, then FIRE to rest.
    fast = spherocyl.System.random(n=150, ar=1.0, phi=0.5, seed=3, compression_rate=0.1, relaxation="fire")
    slow = spherocyl.System.random(n=150, ar=1.0, phi=0.5, seed=3)
    assert fast.n == slow.n == 150 and fast.box == pytest.approx(slow.box, rel=1e-12)
    assert not np.array_equal(fast.positions, slow.positions)
    assert fast.phi == pytest.approx(0.5, rel=1e-12)


def test_random_system_and_state_arrays(system):
    assert system.n == 150
    assert abs(system.phi - 0.5) < 1e-9
    sim = spherocyl.Simulation(system, mu=1.0, shear_rate=1e-2)
    n = system.n
    for name, shape in [
        ("positions", (n, 3)), ("quaternions", (n, 4)), ("axes", (n, 3)), ("velocities", (n, 3)),
        ("angular_velocities", (n, 3)), ("forces", (n, 3)), ("torques", (n, 3)),
        ("diameters", (n,)), ("lengths", (n,)),
    ]:
        a = getattr(sim, name)
        assert a.shape == shape and a.dtype == np.float64, name
    # The arrays are copies.
    p = sim.positions
    p[:] = -1.0
    assert np.all(sim.positions >= 0)
    # Axes are the quaternions' rotation of e_z; lengths are AR * D.
    np.testing.assert_allclose(spherocyl.axes_from_quaternions(sim.quaternions), sim.axes, atol=1e-12)
    np.testing.assert_allclose(sim.lengths, 1.0 * sim.diameters)
    # The shear profile v_x = gd (y - Ly/2) was added at the start.
    ly = sim.box[1]
    np.testing.assert_allclose(sim.velocities[:, 0], 1e-2 * (sim.positions[:, 1] - ly / 2), atol=1e-12)
    assert sim.step == 0 and sim.strain == 0.0


def test_run_returns_series_and_matches_the_state(system):
    sim = spherocyl.Simulation(system, mu=0.5, shear_rate=1e-2)
    out = sim.run(steps=1000, sample_every=100, progress=False)
    assert out["step"].tolist() == list(range(100, 1001, 100))
    np.testing.assert_allclose(out["strain"], 1e-2 * 0.01 * out["step"], rtol=1e-12)
    assert out["pressure_tensor"].shape == (10, 3, 3)
    # The last sample is the current state.
    st = sim.stress()
    assert out["shear_stress"][-1] == st["shear_stress"]
    assert out["pressure"][-1] == st["pressure"]
    pt = sim.pressure_tensor()
    np.testing.assert_allclose(pt["total"], pt["kinetic"] + pt["contact"], rtol=1e-12, atol=1e-18)
    assert st["shear_stress"] == -pt["total"][0, 1]
    # Contacts: overlaps positive, normal forces along the normal, friction within Coulomb.
    c = sim.contacts()
    assert len(c["i"]) > 0 and np.all(c["i"] < c["j"])
    assert np.all(c["overlap"] > 0)
    np.testing.assert_allclose(np.linalg.norm(c["normal"], axis=1), 1.0, atol=1e-12)
    fn = np.linalg.norm(c["normal_force"], axis=1)
    ft = np.linalg.norm(c["tangential_force"], axis=1)
    assert np.all(ft <= 0.5 * fn * (1 + 1e-12) + 1e-15)
    # The contact virial is the contact part of the pressure tensor.
    virial = np.einsum("ka,kb->ab", c["branch"], c["normal_force"] + c["tangential_force"])
    lx, ly, lz = sim.box
    np.testing.assert_allclose(virial / (lx * ly * lz), pt["contact"], rtol=1e-10, atol=1e-16)
    e = sim.energies()
    assert e["total"] == pytest.approx(sum(e[k] for k in ["translational", "rotational", "elastic_normal", "elastic_tangential"]))


def test_from_arrays_round_trip_and_float32(system):
    sim = spherocyl.Simulation(system, shear_rate=0.0, mu=0.0)
    again = spherocyl.System.from_arrays(
        sim.positions.astype(np.float32), sim.quaternions, sim.diameters, sim.lengths, box=sim.box,
    )
    np.testing.assert_allclose(again.positions, sim.positions, rtol=1e-6)
    exact = spherocyl.System.from_arrays(sim.positions, sim.quaternions, sim.diameters, sim.lengths, box=sim.box)
    assert np.array_equal(exact.positions, sim.positions)


def test_observable_functions_on_arrays():
    u = np.tile([[1.0, 0.0, 0.0]], (10, 1))
    s, d = spherocyl.s2(u)
    assert s == pytest.approx(1.0) and abs(abs(d[0]) - 1) < 1e-12
    np.testing.assert_allclose(spherocyl.nematic_tensor(u), np.diag([1.0, -0.5, -0.5]), atol=1e-12)
    np.testing.assert_allclose(spherocyl.local_alignment(u), 1.0)
    v = np.array([[1.0, 1.0, 0.0], [-1.0, -1.0, 0.2], [0.0, 1.0, 0.0]])
    np.testing.assert_allclose(spherocyl.beta_xy(v), [45.0, 45.0, 90.0], atol=1e-9)


def test_contact_classes_of_a_side_and_an_end_contact():
    # Two rods along x, side by side (side contact for both), and a third end-on to the
    # first's tip along x (end contact for both).
    pos = [[5.0, 5.0, 5.0], [5.0, 5.95, 5.0], [6.95, 5.0, 5.0]]
    q_x = [np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0]
    c = spherocyl.contact_classes(pos, [q_x] * 3, [1.0] * 3, [1.0] * 3, (12.0, 12.0, 12.0))
    pairs = {(int(i), int(j)): (bool(a), bool(b)) for i, j, a, b in zip(c["i"], c["j"], c["side_i"], c["side_j"])}
    assert pairs == {(0, 1): (True, True), (0, 2): (False, False)}
    assert c["side"].tolist() == [1, 1, 0] and c["end"].tolist() == [1, 0, 1]


def test_errors_name_the_parameter_and_subclass_builtins(system):
    with pytest.raises(spherocyl.InvalidParameterError, match="mu") as e:
        spherocyl.Simulation(system, mu=-1.0)
    assert isinstance(e.value, ValueError) and isinstance(e.value, spherocyl.SpherocylError)
    with pytest.raises(ValueError, match="restitution"):
        spherocyl.Simulation(system, restitution=1.5)
    with pytest.raises(ValueError, match="dt"):
        spherocyl.Simulation(system, dt=1.0)
    with pytest.raises(ValueError, match="phi"):
        spherocyl.System.random(n=50, phi=0.9)
    with pytest.raises(ValueError, match="relaxation.*damped.*fire"):
        spherocyl.System.random(n=50, relaxation="annealed")
    with pytest.raises(ValueError, match="compression_rate"):
        spherocyl.System.random(n=50, compression_rate=0.0)
    with pytest.raises(ValueError, match=r"positions.*\(N, 3\)"):
        spherocyl.System.from_arrays(np.zeros((3, 2)), np.zeros((3, 4)), [1, 1, 1], [0, 0, 0])
    with pytest.raises(ValueError, match="positions"):
        spherocyl.System.from_arrays([["a", "b", "c"]] * 3, [[1, 0, 0, 0]] * 3, [1] * 3, [0] * 3)
    with pytest.raises(ValueError, match="backend"):
        spherocyl.Simulation(system, backend="quantum")
    with pytest.raises(ValueError, match="steps"):
        spherocyl.Simulation(system).run(progress=False)
    with pytest.raises(ValueError, match="shear.strain"):
        spherocyl.shear(strain=-1.0, out="never.h5")
    with pytest.raises(ValueError, match="unknown key `shear.strian`"):
        spherocyl.shear(shear__strian=1.0)
    assert not os.path.exists("never.h5")


def test_blow_up_is_a_runtime_error(tmp_path):
    with pytest.raises(spherocyl.SimulationError, match="numerical instability") as e:
        spherocyl.shear(n=100, ar=0.0, phi=0.62, rate=1.0, transient=0.0, strain=5.0,
                        shear__sample_interval=0.01, out=tmp_path / "b.h5")
    assert isinstance(e.value, RuntimeError)


def test_run_releases_the_gil(system):
    sim = spherocyl.Simulation(system, shear_rate=1e-2)
    ticks = []
    running = threading.Event()

    def other():
        running.set()
        while len(ticks) < 100000 and not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.0005)

    done = threading.Event()
    t = threading.Thread(target=other)
    t.start()
    running.wait()
    t0 = time.perf_counter()
    sim.run(steps=10000, progress=False)
    t1 = time.perf_counter()
    done.set()
    t.join()
    during = [x for x in ticks if t0 < x < t1]
    # With the GIL held for the whole call the other thread could not tick at all.
    assert t1 - t0 > 0.1 and len(during) > 20, (t1 - t0, len(during))


@pytest.fixture
def python_sigint():
    """Python's own SIGINT handler for the test. `_thread.interrupt_main` does nothing when
    SIGINT is ignored, which is how a shell starts background jobs (`cmd &`), so the tests
    would depend on how pytest was launched."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def test_keyboard_interrupt_leaves_a_usable_state(system, python_sigint):
    sim = spherocyl.Simulation(system, shear_rate=1e-2)
    threading.Timer(0.3, _thread.interrupt_main).start()
    with pytest.raises(KeyboardInterrupt):
        sim.run(steps=10_000_000, progress=False)
    step = sim.step
    assert 0 < step < 10_000_000
    out = sim.run(steps=10, sample_every=10, progress=False)
    assert sim.step == step + 10 and np.isfinite(out["shear_stress"]).all()
    assert np.isfinite(sim.positions).all()


def test_protocol_interrupt_checkpoints_and_resumes(tmp_path, python_sigint):
    path = tmp_path / "i.h5"
    threading.Timer(1.0, _thread.interrupt_main).start()
    with pytest.raises(KeyboardInterrupt, match="resume"):
        spherocyl.shear(n=150, phi=0.5, rate=1e-2, transient=0.1, strain=50.0, out=path)
    assert (tmp_path / "i.h5.checkpoint").exists()
    run = spherocyl.open(path)
    assert not run.complete


def test_python_and_command_line_write_the_same_file(tmp_path, binary):
    args = dict(n=120, ar=0.5, mu=0.5, phi=0.5, rate=1e-2, transient=0.05, strain=0.15, seed=7)
    py = spherocyl.shear(**args, out=tmp_path / "py.h5")
    subprocess.run(
        [str(binary), "shear", "--n", "120", "--ar", "0.5", "--mu", "0.5", "--phi", "0.5", "--rate", "1e-2",
         "--transient", "0.05", "--strain", "0.15", "--seed", "7", "--out", str(tmp_path / "cli.h5"), "--quiet"],
        check=True,
    )
    cli = spherocyl.open(tmp_path / "cli.h5")
    assert py.results["shear_stress"] == cli.results["shear_stress"]
    for name, v in py.series.items():
        assert np.array_equal(v, cli.series[name]), name
    a, b = py.snapshot(-1), cli.snapshot(-1)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.quaternions, b.quaternions)
    # The run file's configuration is the effective one.
    assert py.config["system"]["n"] == 120 and py.config["dynamics"]["mu"] == 0.5
    assert py.results["samples"] == 15


def test_compress_run_file(tmp_path):
    run = spherocyl.compress(n=100, ar=0.0, mu=0.0, phi_min=0.62, phi_max=0.70, phi_step=0.04,
                             compress__max_relax_steps=20000, compress__relax_kinetic_energy=1e-10,
                             out=tmp_path / "c.h5")
    assert run.protocol == "compress" and run.complete
    assert run.stages["phi"].tolist() == pytest.approx([0.62, 0.66, 0.70, 0.66, 0.62])
    assert run.stages["pressure"][2] > 1e-4 > run.stages["pressure"][-1]
    assert run.snapshots == 5


def test_snapshot_round_trip_through_from_arrays(tmp_path):
    run = spherocyl.shear(n=100, ar=1.5, phi=0.45, rate=1e-2, transient=0.0, strain=0.05, out=tmp_path / "r.h5")
    snap = run.snapshot(-1)
    system = spherocyl.System.from_arrays(
        snap.positions, snap.quaternions, snap.diameters, snap.lengths,
        velocities=snap.velocities, angular_velocities=snap.angular_velocities,
        box=tuple(snap.box), offset=snap.offset,
    )
    sim = spherocyl.Simulation(system, mu=1.0, shear_rate=1e-2, shear_profile=False)
    assert np.array_equal(sim.positions, snap.positions)
    np.testing.assert_allclose(sim.quaternions, snap.quaternions, rtol=0, atol=1e-15)
    assert np.array_equal(sim.velocities, snap.velocities)
    np.testing.assert_allclose(sim.angular_velocities, snap.angular_velocities, rtol=1e-12, atol=1e-18)
    assert sim.offset == snap.offset and sim.box == tuple(snap.box)
    # Its contacts are the stored state's: the last sample's coordination number.
    c = sim.contacts()
    assert 2 * len(c["i"]) / 100 == run.series["coordination_number"][-1]


def test_core_observables_follow_the_model_formulas():
    # The core's observables against MODEL.md's formulas written out here in numpy (the
    # analysis module calls the core, so it is no independent check; tests/python/test_analysis.py
    # holds it to the core).
    rng = np.random.default_rng(11)
    u = rng.normal(size=(2000, 3))
    u[:, 0] *= 3.0  # some order along x
    u /= np.linalg.norm(u, axis=1)[:, None]
    t = 1.5 * (np.einsum("ka,kb->ab", u, u) / len(u) - np.eye(3) / 3)
    np.testing.assert_allclose(spherocyl.nematic_tensor(u), t, atol=1e-13)
    beta = np.degrees(np.arctan2(u[:, 1], u[:, 0]))
    beta = np.where(beta > 90, beta - 180, np.where(beta <= -90, beta + 180, beta))
    np.testing.assert_allclose(spherocyl.beta_xy(u), beta, atol=1e-9)
    np.testing.assert_allclose(spherocyl.local_alignment(u), 1.5 * u[:, 0] ** 2 - 0.5, atol=1e-13)
    vals, vecs = np.linalg.eigh(t)
    s_core, d_core = spherocyl.s2(u)
    assert s_core == pytest.approx(vals[-1], abs=1e-12)
    assert abs(abs(np.dot(d_core, vecs[:, -1])) - 1.0) < 1e-9 and d_core[0] > 0


def test_the_fabric_tensor_is_the_mean_normal_dyad_of_the_contacts(system):
    sim = spherocyl.Simulation(system, mu=1.0, shear_rate=1e-2)
    out = sim.run(steps=200, sample_every=100, progress=False)
    assert out["fabric_tensor"].shape == (2, 3, 3)
    n = sim.contacts()["normal"]
    assert len(n) > 10
    direct = np.einsum("ka,kb->ab", n, n) / len(n)
    np.testing.assert_allclose(out["fabric_tensor"][-1], direct, rtol=0, atol=1e-14)


def test_the_run_files_fabric_is_that_of_its_snapshots_contacts(tmp_path):
    run = spherocyl.shear(n=150, phi=0.55, rate=1e-2, transient=0.02, strain=0.06, out=tmp_path / "f.h5")
    snap = run.snapshot(-1)
    assert snap.step == run.series["step"][-1]
    c = spherocyl.contact_classes(snap.positions, snap.quaternions, snap.diameters, snap.lengths,
                                  tuple(snap.box), snap.offset)
    n = c["normal"]
    direct = np.einsum("ka,kb->ab", n, n) / len(n)
    np.testing.assert_allclose(run.series["fabric_tensor"][-1], direct, rtol=0, atol=1e-12)
    mean, err = run.results["fabric_xy"]
    assert mean == run.results["fabric_tensor"][0, 1] and err > 0


def test_a_finished_run_file_is_kept_unless_overwrite(tmp_path):
    keys = dict(n=60, phi=0.45, rate=2e-2, transient=0.02, strain=0.04, out=tmp_path / "r.h5")
    first = spherocyl.shear(**keys)
    before = (tmp_path / "r.h5").read_bytes()
    with pytest.raises(spherocyl.InvalidParameterError, match="finished run.*overwrite=True"):
        spherocyl.shear(**{**keys, "seed": 2})
    assert (tmp_path / "r.h5").read_bytes() == before
    again = spherocyl.shear(**{**keys, "seed": 2}, overwrite=True)
    assert again.config["system"]["seed"] == 2 and first.config["system"]["seed"] == 1
    # What a run would do, refused by name before anything is touched.
    plan = spherocyl.plan("shear", n=1000, phi=0.58)
    assert plan["protocol_steps"] == 400_000 and plan["box_side"] > 10
    with pytest.raises(spherocyl.InvalidParameterError, match="dynamics.shear_rate"):
        spherocyl.plan("shear", rate=1e-300)


def test_every_simd_path_gives_the_same_trajectory(system):
    paths = spherocyl.simd_paths()
    assert paths[0] == "baseline"
    states = []
    for path in paths:
        sim = spherocyl.Simulation(system, mu=1.0, shear_rate=1e-2)
        sim.simd_path = path
        assert sim.simd_path == path
        sim.run(steps=200)
        states.append(np.concatenate([sim.positions, sim.velocities, sim.angular_velocities]))
    for path, s in zip(paths[1:], states[1:]):
        assert np.array_equal(s, states[0]), path
    sim = spherocyl.Simulation(system, mu=1.0, shear_rate=1e-2)
    with pytest.raises(spherocyl.InvalidParameterError, match="simd_path"):
        sim.simd_path = "sse9"


def test_simulation_signature_and_docstring_document_every_parameter():
    import inspect

    sig = inspect.signature(spherocyl.Simulation)
    assert "Ellipsis" not in str(sig), sig
    doc = spherocyl.Simulation.__doc__
    assert "see `spherocyl.Simulation`" not in doc
    for name in sig.parameters:
        assert f"- {name}:" in doc, f"{name} is not documented"
    sim = spherocyl.Simulation(spherocyl.System.random(n=50, ar=1.0, phi=0.3, seed=1))
    assert sim.params["kt_over_kn"] == 2.0 / 7.0
    sim = spherocyl.Simulation(spherocyl.System.random(n=50, ar=1.0, phi=0.3, seed=1), kt_over_kn=0.5)
    assert sim.params["kt_over_kn"] == 0.5
