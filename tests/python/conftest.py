"""Fixtures shared by the Python tests."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def binary():
    """The `spherocyl` command line: target/release/spherocyl (built by `cargo test --release`,
    or here if missing); SPHEROCYL_BIN names another, and SPHEROCYL_BIN=none skips the tests
    that need one (the check of the wheel, where neither cargo nor HDF5 is at hand)."""
    if os.environ.get("SPHEROCYL_BIN") == "none":
        pytest.skip("no command line here (SPHEROCYL_BIN=none)")
    path = pathlib.Path(os.environ.get("SPHEROCYL_BIN", ROOT / "target" / "release" / "spherocyl"))
    if not path.exists():
        subprocess.run(["cargo", "build", "--release"], cwd=ROOT, check=True)
    return path
