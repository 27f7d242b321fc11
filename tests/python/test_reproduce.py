"""`python -m spherocyl.reproduce`: the quick budget end to end (runs, every figure, the fits,
the results table and the report), the plan, and the checks on the sweep files.

The quick budget is run once for the session (one to two minutes on two cores) into the folder
that test_figures.py makes the figures' quick data in (the same sweep files): whichever module
comes first runs the points, the other reads them back."""

import csv
import json
import math
import os
import shutil
import subprocess
import sys

import pytest

import spherocyl
from spherocyl import figures, reproduce
from spherocyl.errors import InvalidParameterError

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


#: The folder (under the session's temporary folder) of the quick budget, shared with
#: test_figures.py.
QUICK_BUDGET = "quick_budget"


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.getbasetemp() / QUICK_BUDGET
    out.mkdir(exist_ok=True)
    p = subprocess.run([sys.executable, "-m", "spherocyl.reproduce", "--budget", "quick", "--out", str(out)],
                       capture_output=True, text=True, timeout=1800)
    assert p.returncode == 0, p.stderr[-3000:]
    return out, p


def test_every_figure_file_is_written(quick):
    out, p = quick
    for name in figures.FIGURES:
        for ext in ("png", "pdf"):
            path = out / "figures" / f"{name}.{ext}"
            assert path.stat().st_size > 1000, path
            assert str(path) in p.stdout


def test_every_fit_is_finite(quick):
    out, _ = quick
    doc = json.loads((out / "fits.json").read_text())
    assert doc["budget"] == "quick"
    fits = doc["fits"]
    assert set(fits) == set(figures.FIGURES)
    required = 0
    for name, values in fits.items():
        assert values, name
        for key, v in values.items():
            if v.get("optional"):
                # a detection that can be absent (no thickening on this curve), with its reason
                assert v["value"] is None or math.isfinite(v["value"])
                assert v["value"] is not None or v["reason"]
                continue
            required += 1
            assert v["value"] is not None and math.isfinite(v["value"]), (name, key, v)
            if v.get("error") is not None:
                assert math.isfinite(v["error"]) and v["error"] >= 0, (name, key, v)
    # the headline fits are there
    for name, key in [("flow_curves", "collapse_phi_c"), ("flow_curves", "collapse_a"), ("flow_curves", "collapse_b"),
                      ("beta_xy", "mu0.peak_angle_deg"), ("beta_xy", "mu1.peak_angle_deg"),
                      ("compress_cycle", "mu0_ar0.1.phi_c"), ("phi_c", "mu0_ar0.phi_c"),
                      ("eta_sigma", "ar1.eta0")]:
        assert key in fits[name], (name, key, sorted(fits[name]))
    assert required > 40


def test_fits_agree_with_the_run_files(quick):
    out, _ = quick
    fits = json.loads((out / "fits.json").read_text())["fits"]
    run = spherocyl.open(out / "runs" / "compress_ar0.1_mu0_phi0.58_rate0e0_seed1.h5")
    assert fits["compress_cycle"]["mu0_ar0.1.phi_c"]["value"] == pytest.approx(run.results["jamming_density"], rel=1e-12)
    # eta_0 of the reference curve: sigma / rate^2 at its lowest rate
    low = spherocyl.open(out / "runs" / "shear_ar1_mu1_phi0.58_rate3e-3_seed1.h5")
    sigma = low.results["shear_stress"][0]
    assert fits["eta_sigma"]["ar1.eta0"]["value"] == pytest.approx(sigma / 3e-3**2, rel=1e-12)
    # the viscosity figure keeps one volume fraction per aspect ratio
    assert {k for k in fits["eta_sigma"] if k.endswith(".phi")} == {"ar0.5.phi", "ar1.phi"}


def test_results_table_has_one_row_per_run(quick):
    out, _ = quick
    points = reproduce.plan("quick", out)
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(points) == len(list((out / "runs").glob("*.h5")))
    by_file = {r["file"]: r for r in rows}
    r = by_file["shear_ar1_mu0_phi0.66_rate1e-2_seed1.h5"]
    assert r["status"] == "complete" and r["protocol"] == "shear"
    assert float(r["system.n"]) == 120 and float(r["dynamics.mu"]) == 0 and float(r["system.phi"]) == 0.66
    assert "flow_curves" in r["figures"] and "s2" in r["figures"]
    run = spherocyl.open(out / "runs" / r["file"])
    mean, err = run.results["shear_stress"]
    assert float(r["shear_stress"]) == mean and float(r["shear_stress_error"]) == err
    c = by_file["compress_ar0_mu1_phi0.58_rate0e0_seed1.h5"]
    assert c["protocol"] == "compress" and c["compress.phi_min"] == "0.54"


def test_report_lists_every_figure_and_the_compute(quick):
    out, _ = quick
    text = (out / "report.md").read_text()
    for name in figures.FIGURES:
        assert f"## {name}" in text and f"figures/{name}.png" in text
    assert "particle-steps" in text and "collapse_phi_c" in text


def test_a_second_call_reads_everything_back(quick):
    out, _ = quick
    before = {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*.h5")}
    lines = []
    reproduce.reproduce("quick", out, max_workers=2, log=lines.append, figures=["r_con"])
    assert lines and all(line.endswith("skipped") for line in lines)
    assert {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*.h5")} == before


def test_plan_lists_points_and_cost(quick, capsys):
    out, _ = quick
    assert reproduce.main(["--budget", "standard", "--out", str(out / "std"), "--plan"]) == 0
    text = capsys.readouterr().out
    last = text.strip().splitlines()[-1]
    assert last.startswith(f"{len(reproduce.plan('standard', out / 'std'))} points")
    assert "particle-steps at most" in last  # compression cycles are bounded above
    assert not (out / "std" / "runs").exists()  # a plan runs nothing


def test_package_sweeps_are_the_examples():
    # examples/paper is the package's folder (a link), so `spherocyl sweep examples/paper/...`
    # and the module run the same sweeps
    ex = os.path.join(ROOT, "examples", "paper")
    if not os.path.isdir(ex):
        pytest.skip("not a source checkout")
    for budget in reproduce.BUDGETS:
        for name, path in reproduce.sweep_files(budget).items():
            with open(path) as a, open(os.path.join(ex, budget, f"{name}.toml")) as b:
                assert a.read() == b.read()


def test_two_configurations_for_one_file_are_refused(tmp_path):
    sweeps = tmp_path / "sweeps"
    shutil.copytree(os.path.dirname(reproduce.sweep_files("quick")["s2"]), sweeps / "quick")
    s2 = sweeps / "quick" / "s2.toml"
    s2.write_text(s2.read_text().replace("strain = 0.2", "strain = 0.3"))
    with pytest.raises(InvalidParameterError, match=r"two configurations, in the sweeps of flow_curves and s2 \(shear.strain"):
        reproduce.plan("quick", tmp_path / "out", sweeps_dir=sweeps)
    assert reproduce.main(["--budget", "quick", "--out", str(tmp_path / "o"), "--sweeps", str(sweeps)]) == 2
    with pytest.raises(InvalidParameterError, match="budget `huge`"):
        reproduce.plan("huge", tmp_path)


def test_a_run_file_of_another_configuration_is_not_reused(tmp_path):
    grid = {"mu": [0.0]}
    keys = dict(n=60, phi=0.45, rate=1e-2, strain=0.05, transient=0.01)
    t = spherocyl.sweep(grid, out_dir=tmp_path, max_workers=1, **keys)
    assert list(t["status"]) == ["ran"]
    t = spherocyl.sweep(grid, out_dir=tmp_path, max_workers=1, **{**keys, "strain": 0.06})
    assert "another configuration (shear.strain = 0.05 there, 0.06 here)" in t["status"][0]


def test_the_command_line_runs_on_a_dask_scheduler(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        with distributed.get_task_stream(client) as tasks:
            code = reproduce.main(["--budget", "quick", "--out", str(tmp_path), "--figure", "beta_xy",
                                   "--scheduler", cluster.scheduler_address])
        assert code == 0
    # the two points of the figure ran as tasks of the cluster
    assert len([t for t in tasks.data if "run_point" in t["key"]]) == 2, [t["key"] for t in tasks.data]
    assert (tmp_path / "figures" / "beta_xy.png").exists()
    fits = json.loads((tmp_path / "fits.json").read_text())["fits"]
    assert set(fits) == {"beta_xy"} and fits["beta_xy"]["mu0.peak_angle_deg"]["value"] is not None
    assert len(list((tmp_path / "runs").glob("*.h5"))) == 2


def test_the_gpu_backend_batches_the_shear_points_and_agrees_with_the_cpu(quick, tmp_path):
    cpu_out, _ = quick
    res = reproduce.reproduce("quick", tmp_path, figures=["r_con"], backend="gpu", log=lambda m: None)
    assert not res["failed"], res["failed"]
    assert (tmp_path / "figures" / "r_con.png").stat().st_size > 1000
    files = sorted((tmp_path / "runs").glob("shear_*.h5"))
    assert len(files) == 12
    for f in files:
        gpu = spherocyl.open(f).results
        cpu = spherocyl.open(cpu_out / "runs" / f.name).results
        assert str(gpu["backend"]).startswith("gpu") and cpu["backend"] == "cpu", (gpu["backend"], cpu["backend"])
        for name in ("shear_stress", "pressure"):
            (a, ea), (b, eb) = gpu[name], cpu[name]
            assert abs(a - b) <= 4 * math.hypot(ea, eb), (f.name, name, a, ea, b, eb)
    with pytest.raises(InvalidParameterError, match="backend"):
        reproduce.reproduce("quick", tmp_path, figures=["r_con"], backend="tpu")


def test_every_budget_plans_and_the_targeted_one_has_what_its_claims_need(tmp_path):
    import tomllib

    for budget in reproduce.BUDGETS:
        assert reproduce.plan(budget, tmp_path / budget)  # no file with two configurations
    points = reproduce.plan("targeted", tmp_path / "t")
    conf = {p: tomllib.loads(pt.config_toml) for p, pt in points.items()}

    def where(fig, **want):
        out = []
        for p, pt in points.items():
            c = conf[p]
            flat = {k2: v2 for v in c.values() if isinstance(v, dict) for k2, v2 in v.items()}
            if fig in pt.figures and all(flat.get(k) == v for k, v in want.items()):
                out.append(flat)
        return out

    # rows 4, 16: rates down to 1e-4, three per decade, three seeds, four aspect ratios
    eta = where("eta_sigma", shear_rate=1e-4)
    assert {c["aspect_ratio"] for c in eta} == {0.001, 0.5, 1.0, 2.0}
    assert sorted({c["seed"] for c in eta}) == [1, 2, 3]
    assert len({c["shear_rate"] for c in where("eta_sigma")}) == 7
    # row 6: both sides of phi_c ~ 0.707, two seeds, and N = 4000
    fc = where("flow_curves", mu=0.0)
    assert {c["seed"] for c in fc if c["n"] == 1000} == {1, 2}
    assert min(c["phi"] for c in fc) < 0.70 < 0.71 < max(c["phi"] for c in fc)
    assert {c["phi"] for c in fc if c["n"] == 4000} == {0.68, 0.70, 0.72, 0.74}
    assert min(c["shear_rate"] for c in fc if c["n"] == 4000) == 3e-4
    # row 11: rate 1e-4, three seeds
    assert sorted(c["seed"] for c in where("r_con", shear_rate=1e-4)) == [1, 2, 3]
    # rows 14, 15: steps of 0.005, a cap of 2e5 steps, three seeds
    cyc = where("compress_cycle")
    assert len(cyc) == 3 and all(c["phi_step"] == 0.005 and c["max_relax_steps"] == 200000 for c in cyc)
    assert all(c["relaxation"] == "fire" for c in cyc)  # force balance at every stage
    # rows 17, 18: flow curves for phi_c at every AR, with and without friction
    assert {(c["aspect_ratio"], c["mu"]) for c in where("phi_c")} == {(a, m) for a in (0.0, 0.1, 0.5, 1.0, 2.0)
                                                                     for m in (0.0, 1.0)}
    # ... and AR = 0.1 and 0.5 near their phi_c from rate 3e-4 with three seeds
    for ar in (0.1, 0.5):
        for mu in (0.0, 1.0):
            low = where("phi_c", aspect_ratio=ar, mu=mu, shear_rate=3e-4)
            assert sorted({c["seed"] for c in low}) == [1, 2, 3] and len({c["phi"] for c in low}) >= 4, (ar, mu)
