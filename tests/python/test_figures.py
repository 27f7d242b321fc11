"""The figures module: every figure from the quick data set, its files and its content, and the
command line (`python -m spherocyl.figures`).

The quick data of all figures (the sweep files of spherocyl/paper/quick/) is made once for the
session, about half a minute on two cores, in the folder where test_reproduce.py runs the quick
budget: the same sweeps, so whichever module comes first runs the points and the other reads
them back. Every other test reads it back.
"""

import dataclasses
import os
import subprocess
import sys
import time

import matplotlib.image
import numpy as np
import pytest

import spherocyl
from spherocyl import _toml, figures, reproduce
from spherocyl.sweep import file_points

#: The folder (under the session's temporary folder) of the quick budget, shared with
#: test_reproduce.py; the run files are in its runs/.
QUICK_BUDGET = "quick_budget"


@pytest.fixture(scope="module")
def quick_table(tmp_path_factory):
    d = tmp_path_factory.getbasetemp() / QUICK_BUDGET / "runs"
    t0 = time.perf_counter()
    table = figures.make_quick_data("all", d)
    elapsed = time.perf_counter() - t0
    print(f"\nquick data for all figures: {table['file'].nunique()} points in {elapsed:.1f} s, "
          f"{int((table['status'] == 'ran').sum())} run")
    # each point runs once (or was run by test_reproduce.py): a point that several sweep files
    # share is read back by all but the first
    first = table.drop_duplicates("file")
    assert first["status"].isin(["ran", "skipped"]).all(), first[["file", "status"]]
    assert (table[table.duplicated("file")]["status"] == "skipped").all()
    return d, table


@pytest.fixture(scope="module")
def data_dir(quick_table):
    return quick_table[0]


def sweep_configs(name, protocol=None):
    """The configurations of the points of figure ``name``'s quick sweep file, by run file name
    (only if the sweep's protocol is ``protocol``, when given)."""
    (path,) = figures.quick_datasets(name).values()
    proto, pts = file_points(path)
    if protocol is not None and proto != protocol:
        return {}
    return {os.path.basename(p): _toml.loads(text) for p, text, _, _ in pts}


@pytest.fixture(scope="module")
def runs(data_dir):
    return figures.load_runs(data_dir)


@pytest.fixture(scope="module")
def out_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("figures")


def _lines(ax, gid):
    return [ln for ln in ax.get_lines() if ln.get_gid() == gid]


def _notes(fig):
    return [t for ax in fig.axes for t in ax.texts if t.get_gid() == "note"]


def _check_files(paths, name):
    png, pdf = paths
    assert png.endswith(f"{name}.png") and pdf.endswith(f"{name}.pdf")
    for p in paths:
        with open(p, "rb") as f:
            head = f.read(8)
        assert len(head) == 8
    assert head[:5] == b"%PDF-"
    image = matplotlib.image.imread(png)
    w, h = figures.FIGURE_SIZES[name]
    assert image.shape[:2] == (round(h * figures.DPI), round(w * figures.DPI))
    # not a blank canvas
    assert image[..., :3].std() > 0.05


@pytest.mark.parametrize("name", figures.FIGURES)
def test_each_figure_writes_png_and_pdf(name, data_dir, out_dir):
    paths = getattr(figures, name)(data_dir, out_dir)
    _check_files(paths, name)


def test_quick_data_are_the_quick_sweep_files(quick_table, runs):
    data_dir, table = quick_table
    budget = reproduce.sweep_files("quick")
    assert figures.quick_datasets("all") == budget
    for name in figures.FIGURES:
        (path,) = figures.quick_datasets(name).values()
        assert path == budget[name] and path.endswith(os.path.join("paper", "quick", f"{name}.toml"))
        # the table lists each sweep file's own points
        rows = table[table["dataset"] == name]
        assert sorted(os.path.basename(f) for f in rows["file"]) == sorted(sweep_configs(name))
    # the figures' quick data are the quick budget of `python -m spherocyl.reproduce`
    planned = {os.path.normpath(p) for p in reproduce.plan("quick", data_dir.parent)}
    assert {os.path.normpath(f) for f in table["file"]} == planned
    assert {os.path.normpath(f) for f in runs.files} == planned
    # every point of the sweep files is a complete run with that point's parameters
    shear_points = {(c["system"]["aspect_ratio"], c["dynamics"]["mu"], c["system"]["phi"], c["dynamics"]["shear_rate"])
                    for name in figures.FIGURES for c in sweep_configs(name, "shear").values()}
    assert set(zip(runs.shear["ar"], runs.shear["mu"], runs.shear["phi"], runs.shear["rate"])) == shear_points
    shear = runs.shear
    assert set(shear["mu"]) == {0.0, 1.0}
    assert {0.1, 0.5, 1.0} <= set(shear["ar"])
    assert set(runs.compress["ar"]) == {0.0, 0.1, 0.5}
    assert not runs.skipped
    assert (shear["sigma"] > 0).all()


def test_flow_curves_content(runs):
    fig = figures.draw("flow_curves", runs)
    ax_f, ax_0, ax_c = fig.axes[:3]
    ar1 = runs.shear[runs.shear["ar"] == 1.0]
    groups = ar1.groupby(["mu", "phi"]).ngroups
    for ax in (ax_f, ax_0):
        assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    curves_f, curves_0 = _lines(ax_f, "curve"), _lines(ax_0, "curve")
    assert len(curves_f) + len(curves_0) == groups
    assert len(curves_0) == ar1[ar1["mu"] == 0]["phi"].nunique()
    # each curve is one flow curve: its points are the rates of that (mu, phi)
    assert all(len(ln.get_xdata()) == ar1["rate"].nunique() for ln in curves_f + curves_0)
    # the collapse: drawn (one rescaled curve per frictionless phi) or a note saying why not
    collapsed = _lines(ax_c, "collapse")
    if collapsed:
        assert len(collapsed) == len(curves_0)
        assert any(t.get_gid() == "collapse_fit" for t in ax_c.texts)
    else:
        assert any(t.get_gid() == "note" for t in ax_c.texts)


def test_flow_curves_without_enough_phi_values_leave_a_note(runs):
    few = dataclasses.replace(runs, shear=runs.shear[runs.shear["phi"] < 0.7])
    fig = figures.draw("flow_curves", few)
    ax_c = fig.axes[2]
    assert not _lines(ax_c, "collapse")
    (note,) = [t for t in ax_c.texts if t.get_gid() == "note"]
    assert "collapse not fitted" in note.get_text()


def test_s2_content(runs):
    fig = figures.draw("s2", runs)
    ar1 = runs.shear[runs.shear["ar"] == 1.0]
    axes = fig.axes[:2]
    assert sum(len(_lines(ax, "curve")) for ax in axes) == ar1.groupby(["mu", "phi"]).ngroups
    for ax in axes:
        assert ax.get_xscale() == "log"
        for ln in _lines(ax, "curve"):
            y = np.asarray(ln.get_ydata(), float)
            assert np.all((y >= 0) & (y <= 1))
        assert len(_lines(ax, "floor")) == 1


def test_beta_xy_content(runs):
    fig = figures.draw("beta_xy", runs)
    top, bottom = fig.axes[:2]
    for ax in (top, bottom):
        (hist,) = _lines(ax, "histogram")
        (peak,) = _lines(ax, "peak")
        x = np.asarray(peak.get_xdata(), float)[0]
        assert -90 < x <= 90
        # the step curve is a normalised density per degree
        edges = np.asarray(hist.get_xdata(), float)
        dens = np.asarray(hist.get_ydata(), float)[:-1]
        assert np.sum(dens * np.diff(edges)) == pytest.approx(1.0, rel=1e-6)
    assert "0" in top.get_title() and "1" in bottom.get_title()


def test_r_con_content(runs):
    fig = figures.draw("r_con", runs)
    ax = fig.axes[0]
    sub = runs.shear[runs.shear["ar"] == 0.1]
    curves = _lines(ax, "curve")
    assert len(curves) == sub.groupby(["mu", "phi"]).ngroups
    assert ax.get_xscale() == "log"
    for ln in curves:
        y = np.asarray(ln.get_ydata(), float)
        assert np.all(np.isfinite(y) & (y > 0))
    (ref,) = _lines(ax, "area_ratio")
    assert np.asarray(ref.get_ydata(), float)[0] == pytest.approx(0.1)


def test_eta_sigma_content(runs):
    fig = figures.draw("eta_sigma", runs)
    ax = fig.axes[0]
    fr = runs.shear[runs.shear["mu"] == 1.0]
    curves = _lines(ax, "curve")
    assert len(curves) == fr.groupby(["ar", "phi"]).ngroups
    assert fr["ar"].nunique() >= 2
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    for ln in curves:  # eta = sigma / rate^2 is plotted against sigma, sorted by sigma
        x = np.asarray(ln.get_xdata(), float)
        assert np.all(np.diff(x) >= 0)


def test_phi_c_content(runs):
    fig = figures.draw("phi_c", runs)
    ax = fig.axes[1]
    cp = runs.compress
    finite = cp[np.isfinite(cp["phi_c"])]
    curves = _lines(ax, "curve")
    assert len(curves) == finite["mu"].nunique()
    plotted = sum(len(ln.get_xdata()) for ln in curves) + len(_lines(ax, "bound"))
    assert plotted == cp.groupby(["mu", "ar"]).ngroups
    for ln in curves:
        y = np.asarray(ln.get_ydata(), float)
        assert np.all((y > 0.5) & (y < 0.8))


def test_compress_cycle_content(runs):
    fig = figures.draw("compress_cycle", runs)  # default: AR = 0.1, mu = 0
    ax_p, ax_z, twin = fig.axes
    row = runs.compress[(runs.compress["ar"] == 0.1) & (runs.compress["mu"] == 0)].iloc[0]
    st = runs.files[row.file].stages
    up, down = _lines(ax_p, "cycle")
    n_up = int((st["compressing"] > 0).sum())
    # the decompression branch starts at the top of the compression one
    assert len(up.get_xdata()) == n_up and len(down.get_xdata()) == len(st["phi"]) - n_up + 1
    assert np.allclose(np.sort(up.get_xdata()), np.sort(st["phi"][st["compressing"] > 0]))
    assert ax_p.get_yscale() == "log"
    contacts = _lines(ax_z, "contacts")
    assert len(contacts) == 4  # end and side, both branches
    end_down = contacts[0]
    assert np.allclose(end_down.get_ydata(), st["end_contacts_per_particle"][np.r_[n_up - 1:len(st["phi"])]])
    (ratio,) = _lines(twin, "ratio")
    r = np.asarray(ratio.get_ydata(), float)
    side = st["side_contacts_per_particle"][n_up - 1:]
    end = st["end_contacts_per_particle"][n_up - 1:]
    ok = end > 0
    assert np.allclose(r[ok], side[ok] / end[ok])
    if np.isfinite(row.phi_c):
        marks = _lines(ax_p, "phi_c") + _lines(ax_z, "phi_c")
        assert len(marks) == 2 and all(np.allclose(m.get_xdata(), row.phi_c) for m in marks)


def test_restrict_keeps_only_the_named_runs(runs):
    files = list(runs.shear[runs.shear["ar"] == 0.1]["file"])[:3]
    sub = figures.restrict(runs, files)
    assert sorted(sub.shear["file"]) == sorted(files) and sub.compress.empty
    assert set(sub.files) == set(files)
    with pytest.raises(figures.FigureDataError):
        figures.restrict(runs, ["/no/such/file.h5"])


def test_snapshot_draws_one_segment_per_particle(runs):
    (n,) = {c["system"]["n"] for c in sweep_configs("snapshot").values()}
    fig = figures.draw("snapshot", runs)
    panels = [ax for ax in fig.axes if any(c.get_gid() == "particles" for c in ax.collections)]
    assert 1 <= len(panels) <= 3
    for ax in panels:
        (lc,) = [c for c in ax.collections if c.get_gid() == "particles"]
        segments = lc.get_segments()
        assert len(segments) == n
        assert all(len(s) == 2 for s in segments)
        widths = np.asarray(lc.get_linewidths(), float)
        assert widths.size == len(segments) and np.all(widths > 0)
        # two particle sizes (D = 1 and 1.4): two line widths
        assert len(np.unique(np.round(widths, 6))) == 2
        s = np.asarray(lc.get_array(), float)
        assert np.all((s >= -0.5 - 1e-9) & (s <= 1 + 1e-9))


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "spherocyl.figures", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


def test_cli_quick_on_existing_data(data_dir, tmp_path):
    # the quick data are there already: --quick reads them back, then draws
    out = tmp_path / "cli"
    r = _cli("s2", "--data", data_dir, "--out", out, "--quick", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "0 run" in r.stderr
    printed = r.stdout.split()
    assert printed == [str(out / "s2.png"), str(out / "s2.pdf")]
    _check_files(printed, "s2")


def test_cli_errors(tmp_path):
    r = _cli("no_such_figure", "--data", tmp_path, "--out", tmp_path, cwd=tmp_path)
    assert r.returncode == 2
    assert "unknown figure `no_such_figure`" in r.stderr and "flow_curves" in r.stderr
    assert "Traceback" not in r.stderr
    empty = tmp_path / "empty"
    empty.mkdir()
    r = _cli("s2", "--data", empty, "--out", tmp_path / "o", cwd=tmp_path)
    assert r.returncode == 2
    assert "no .h5 files" in r.stderr and "Traceback" not in r.stderr
    r = _cli("s2", "--data", tmp_path / "missing", "--out", tmp_path / "o", cwd=tmp_path)
    assert r.returncode == 2 and "does not exist" in r.stderr and "Traceback" not in r.stderr


def test_api_errors(tmp_path):
    with pytest.raises(figures.FigureDataError, match="no .h5 files"):
        figures.s2(tmp_path, tmp_path / "out")
    with pytest.raises(spherocyl.InvalidParameterError, match="unknown figure"):
        figures.make_quick_data("nope", tmp_path)
    with pytest.raises(spherocyl.InvalidParameterError, match="unknown figure"):
        figures.draw("all", tmp_path)
