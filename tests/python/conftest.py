"""Fixtures shared by the Python tests."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def binary():
    """The `spherocyl` command line: target/release/spherocyl (built by `cargo test --release`,
    or here if missing); SPHEROCYL_BIN names another."""
    path = pathlib.Path(os.environ.get("SPHEROCYL_BIN", ROOT / "target" / "release" / "spherocyl"))
    if not path.exists():
        subprocess.run(["cargo", "build", "--release"], cwd=ROOT, check=True)
    return path
