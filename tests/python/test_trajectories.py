"""Unwrapped trajectories of run files: exact across the Lees-Edwards boundary, with the
non-affine mean-squared displacement of a sheared fluid growing linearly at long times, and
the velocity profile of a homogeneous flow on the imposed line.

The checks are against the particles' own velocities (an independent record of the motion)
and against the kinematics of shear flow, not against numbers printed by the code.
"""

import subprocess

import h5py
import numpy as np
import pytest

import spherocyl
from spherocyl import analysis as an

N = 300


def _shear(binary, out, phi, rate, strain, snapshot):
    subprocess.run(
        [str(binary), "shear", "--n", str(N), "--ar", "0", "--phi", str(phi), "--mu", "0",
         "--rate", str(rate), "--transient", "0.5", "--strain", str(strain),
         "--set", f"shear.sample_interval={min(snapshot, 0.01)}",
         "--set", f"shear.snapshot_interval={snapshot}", "--out", str(out), "--quiet"],
        check=True,
    )
    return out


@pytest.fixture(scope="module")
def fine_run(binary, tmp_path_factory):
    """Frictionless spheres sheared fast, a snapshot every 10 steps: velocities between
    frames change little, so the path between frames is nearly the trapezoid of them."""
    return _shear(binary, tmp_path_factory.mktemp("traj") / "fine.h5", 0.62, 5e-2, 1.5, 0.005)


@pytest.fixture(scope="module")
def fluid_run(binary, tmp_path_factory):
    """A dense frictionless fluid (phi 0.62, below jamming at about 0.648) sheared to a strain
    of 12.5, a snapshot every 0.02."""
    return _shear(binary, tmp_path_factory.mktemp("traj") / "fluid.h5", 0.62, 1e-2, 12, 0.02)


def test_unwrapped_positions_move_as_the_velocities_say(fine_run):
    run = spherocyl.open(fine_run)
    tr = run.trajectory()
    dt = np.diff(tr.time)[:, None, None]
    step = np.diff(tr.unwrapped, axis=0)
    trapezoid = 0.5 * (tr.velocities[1:] + tr.velocities[:-1]) * dt
    residual = np.linalg.norm(step - trapezoid, axis=2)
    with h5py.File(fine_run) as f:
        images = f["particles/all/image/value"][...]
    crossed = np.diff(images[..., 1], axis=0) != 0
    # The test means something only if particles crossed the sheared boundary, and the offset
    # was far from zero when they did.
    assert crossed.sum() >= 10, crossed.sum()
    # Between frames a particle moves 10 steps at about gd Ly / 2 = 0.2: the residual of the
    # trapezoid is second order in the time between frames, far below a diameter. Every
    # wrong unwrapping (a missing box length or offset) is off by one of those, Lx = 8.4.
    assert residual.max() < 0.02, residual.max()
    # Without the offset term n_y D, the crossing particles jump by the offset.
    lengths = tr.box[:, None, :]
    with h5py.File(fine_run) as f:
        pos = f["particles/all/position/value"][...]
    naive = pos + images * lengths
    naive_step = np.linalg.norm(np.diff(naive, axis=0) - trapezoid, axis=2)
    assert np.median(naive_step[crossed]) > 0.5
    # The snapshot accessor is the same definition.
    assert np.array_equal(run.unwrapped(-1), tr.unwrapped[-1])
    assert np.array_equal(run.snapshot(3).unwrapped, tr.unwrapped[3])


def test_live_simulation_unwraps_with_the_same_definition():
    system = spherocyl.System.random(n=60, ar=0.0, phi=0.3, seed=3)
    sim = spherocyl.Simulation(system, mu=0.0, shear_rate=0.5)
    sim.run(4000, progress=False)
    r = sim.unwrapped_positions
    assert np.abs(sim.images[:, 1]).max() >= 1
    want = spherocyl._core.unwrap_positions(sim.positions, sim.images, sim.total_offset, sim.box)
    assert np.array_equal(r, want)
    lx, ly, lz = sim.box
    d = sim.total_offset
    assert np.allclose(r[:, 0], sim.positions[:, 0] + sim.images[:, 0] * lx + sim.images[:, 1] * d)
    assert np.allclose(r[:, 1], sim.positions[:, 1] + sim.images[:, 1] * ly)


def _slopes(lag_strain, msd, lo, hi):
    sel = (lag_strain >= lo) & (lag_strain <= hi)
    assert sel.sum() >= 5
    return np.array([np.polyfit(np.log(lag_strain[sel]), np.log(msd[sel, c]), 1)[0] for c in range(3)])


def test_non_affine_msd_of_a_sheared_fluid_grows_linearly_at_long_times(fluid_run):
    tr = spherocyl.open(fluid_run).trajectory()
    na = an.non_affine_displacements(tr.unwrapped, tr.strain, float(tr.box[0, 1]))
    msd = an.mean_squared_displacement(na, max_lag=len(tr.strain) // 3)
    lag_strain = msd.lag * np.diff(tr.strain).mean()
    # Short lags: faster than linear (ballistic and caged motion between collisions).
    assert np.all(_slopes(lag_strain, msd.msd, 0.05, 0.2) > 1.3)
    # Long lags: diffusive in every direction, x counted relative to the flow.
    long = _slopes(lag_strain, msd.msd, 1.5, 4.0)
    assert np.all(np.abs(long - 1.0) < 0.15), long
    # y and z have no affine part; x without the subtraction is advected (slope about 2).
    raw = an.mean_squared_displacement(tr.unwrapped - tr.unwrapped[0], max_lag=len(tr.strain) // 3)
    assert np.allclose(raw.msd[:, 1:], msd.msd[:, 1:])
    assert _slopes(lag_strain, raw.msd, 1.5, 4.0)[0] > 1.7


def test_velocity_profile_of_a_homogeneous_flow_is_the_imposed_line(fluid_run):
    tr = spherocyl.open(fluid_run).trajectory()
    with h5py.File(fluid_run) as f:
        pos = f["particles/all/position/value"][...]
        vel = f["particles/all/velocity/value"][...]
    ly = float(tr.box[0, 1])
    p = an.velocity_profile(pos[20:], vel[20:], ly, tr.shear_rate, bins=6)
    assert p.count.sum() == pos[20:].shape[0] * N
    slope = np.polyfit(p.y, p.vx, 1)[0]
    assert abs(slope / tr.shear_rate - 1) < 0.1, slope
    assert np.all(np.abs(p.vx - p.affine) < 5 * p.error + 0.05 * tr.shear_rate * ly)


def test_displacement_functions_refuse_bad_input():
    r = np.zeros((4, 2, 3))
    with pytest.raises(ValueError, match="strain"):
        an.non_affine_displacements(r, [0, 1], 5.0)
    with pytest.raises(ValueError, match="box_ly"):
        an.non_affine_displacements(r, [0, 1, 2, 3], -1.0)
    with pytest.raises(ValueError, match="max_lag"):
        an.mean_squared_displacement(r, max_lag=4)
    with pytest.raises(ValueError, match="shape"):
        an.mean_squared_displacement(np.zeros((1, 2, 3)))
    with pytest.raises(ValueError, match="bins"):
        an.velocity_profile(r, r, 5.0, 0.1, bins=0)


def test_non_affine_displacement_of_pure_affine_motion_is_zero():
    # Particles carried exactly by the flow x = x0 + gamma (y0 - Ly/2), y and z fixed.
    rng = np.random.default_rng(1)
    ly = 7.0
    r0 = rng.uniform(-3, 10, size=(50, 3))
    gamma = np.linspace(0, 2.5, 30)
    r = np.repeat(r0[None], len(gamma), axis=0)
    r[..., 0] += gamma[:, None] * (r0[None, :, 1] - ly / 2)
    assert np.abs(an.non_affine_displacements(r, gamma, ly)).max() < 1e-12


def test_files_of_earlier_versions_refuse_unwrapping_by_name(fine_run, tmp_path):
    old = tmp_path / "old.h5"
    old.write_bytes(fine_run.read_bytes())
    with h5py.File(old, "r+") as f:
        del f["particles/all/box/lees_edwards_total_offset"]
    run = spherocyl.open(old)
    with pytest.raises(spherocyl.InvalidParameterError, match="lees_edwards_total_offset"):
        run.trajectory()
    with pytest.raises(spherocyl.InvalidParameterError, match="lees_edwards_total_offset"):
        run.unwrapped(0)
