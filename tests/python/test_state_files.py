"""Simulation.save / Simulation.load continue bit for bit, histories included; progress reaches
notebooks and pipes."""

import io
import subprocess
import sys

import numpy as np
import pytest

import spherocyl
from spherocyl.progress import LineProgress


def _sheared(seed=4):
    system = spherocyl.System.random(n=120, ar=1.0, phi=0.55, seed=seed)
    sim = spherocyl.Simulation(system, mu=1.0, shear_rate=1e-2)
    sim.run(1500, progress=False)
    return sim


def _state(sim):
    c = sim.contacts()
    return [sim.positions, sim.velocities, sim.quaternions, sim.angular_velocities, sim.images,
            c["i"], c["j"], c["history"], c["tangential_force"]]


def test_a_loaded_simulation_continues_bit_for_bit(tmp_path):
    a = _sheared()
    path = tmp_path / "state.h5"
    a.save(path)
    b = spherocyl.Simulation.load(path)
    assert b.step == a.step and b.offset == a.offset and b.total_offset == a.total_offset
    # Frictional contacts with loaded springs: what from_arrays would lose.
    assert np.abs(a.contacts()["history"]).max() > 0
    a.run(700, progress=False)
    b.run(700, progress=False)
    for x, y in zip(_state(a), _state(b)):
        assert np.array_equal(x, y)
    # And the same as never stopping.
    c = _sheared()
    c.run(700, progress=False)
    for x, y in zip(_state(c), _state(b)):
        assert np.array_equal(x, y)


def test_save_refuses_to_overwrite_and_load_refuses_what_is_not_a_state(tmp_path, binary):
    sim = _sheared()
    path = tmp_path / "state.h5"
    sim.save(path)
    with pytest.raises(spherocyl.InvalidParameterError, match="overwrite=True"):
        sim.save(path)
    sim.save(path, overwrite=True)
    # A damaged state: one flipped byte in the positions.
    raw = bytearray(path.read_bytes())
    import h5py

    with h5py.File(path, "r") as f:
        offset = f["simulation/position"].id.get_offset()
    raw[offset + 3] ^= 0x10
    bad = tmp_path / "bad.h5"
    bad.write_bytes(bytes(raw))
    with pytest.raises(spherocyl.SpherocylError, match="digest"):
        spherocyl.Simulation.load(bad)
    run = tmp_path / "run.h5"
    subprocess.run([str(binary), "shear", "--n", "100", "--ar", "0", "--phi", "0.5", "--rate", "1e-2",
                    "--transient", "0.01", "--strain", "0.02", "--out", str(run), "--quiet"], check=True)
    with pytest.raises(spherocyl.SpherocylError, match="not a saved simulation state"):
        spherocyl.Simulation.load(run)
    with pytest.raises(spherocyl.SpherocylError, match="state"):
        spherocyl.Simulation.load(tmp_path / "missing.h5")


def test_progress_reaches_a_python_object_and_a_pipe():
    sim = _sheared()

    class Recorder:
        def __init__(self):
            self.calls = []

        def start(self, total):
            self.calls.append(("start", total))

        def update(self, done, total, message):
            self.calls.append(("update", done, total))

        def note(self, text):
            self.calls.append(("note", text))

        def close(self, finished):
            self.calls.append(("close", finished))

    r = Recorder()
    sim.run(3000, progress=r)
    assert r.calls[0] == ("start", 3000)
    assert r.calls[-1] == ("close", True)
    updates = [c for c in r.calls if c[0] == "update"]
    assert updates and updates[-1][1:] == (3000, 3000)
    with pytest.raises(spherocyl.InvalidParameterError, match="progress"):
        sim.run(10, progress=object())
    # stderr a pipe, no tqdm in the way: a line per report reaches Python's sys.stderr.
    out = io.StringIO()
    sim.run(2000, progress=LineProgress(stream=out, min_seconds=0.0))
    lines = out.getvalue().splitlines()
    assert lines and lines[-1].startswith("2000/2000 steps (100%)")


def test_default_progress_in_a_pipe_writes_lines_not_a_terminal_bar():
    code = (
        "import spherocyl, sys\n"
        "s = spherocyl.Simulation(spherocyl.System.random(n=60, ar=0.0, phi=0.4, seed=1), shear_rate=1e-2)\n"
        "import spherocyl.progress as p\n"
        "r = p.reporter()\n"
        "print(type(r).__name__)\n"
        "s.run(500)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() in ("TqdmProgress", "LineProgress")
    assert "500" in done.stderr


def test_protocol_runs_report_to_python_in_a_pipe(tmp_path):
    # spherocyl.shear(quiet=False) with stderr a pipe (as in a notebook, where the engine's own
    # stderr is not shown): the reports reach Python's sys.stderr.
    code = (
        "import spherocyl\n"
        f"spherocyl.shear(n=60, ar=0.0, phi=0.4, rate=1e-2, transient=0.01, strain=0.02, out={str(tmp_path / 'p.h5')!r}, quiet=False)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "100%" in done.stderr, done.stderr
