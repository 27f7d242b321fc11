"""The Python example of README.md runs as written."""

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_readme_python_example_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "README.md has no Python example"
    monkeypatch.chdir(tmp_path)
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "py_run.h5").exists()


def test_analysis_guide_examples_run(tmp_path, monkeypatch):
    """docs/analysis.md: every Python block, in order, as a user would paste them."""
    text = (ROOT / "docs" / "analysis.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 5, "docs/analysis.md lost its examples"
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    for code in blocks:
        exec(compile(code, "docs/analysis.md", "exec"), scope)
    assert (tmp_path / "analysis_run.xyz").exists()
    png = tmp_path / "snapshot.png"
    assert png.exists() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(scope["flow"]) == 2 and (scope["flow"]["status"] == "ran").all()
