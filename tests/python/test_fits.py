"""The reproduction's fits on synthetic data whose answer is known: the jamming density under
shear (yield stress and collapse), contacts extrapolated to phi_c, several seeds of one
compression cycle, and flow curves of two system sizes kept apart."""

import math
import types

import numpy as np
import pandas as pd
import pytest

from spherocyl.figures.data import Runs, _shear
from spherocyl.figures.jamming import sheared_jamming
from spherocyl.reproduce import fits

PHI_C, A, B = 0.665, 1.1, 2.0


def _sigma(phi, rate):
    """A flow curve obeying the frictionless collapse exactly: above phi_c a yield stress
    |dphi|^a and a square-root branch, below Bagnold (sigma ~ rate^2) turning into the same
    square root at large rate |dphi|^-b."""
    d = abs(phi - PHI_C)
    x = rate / d**B
    f = 1.0 + np.sqrt(x) if phi > PHI_C else x**2 / (1.0 + x**1.5)
    return d**A * f


def _table(phis, rates, *, mu=0.0, n=1000, seeds=(1,), noise=0.01, seed=0, sigma=_sigma):
    rng = np.random.default_rng(seed)
    rows = []
    for sd in seeds:
        for p in phis:
            for r in rates:
                s = sigma(p, r) * math.exp(noise * rng.standard_normal())
                rows.append(dict(ar=1.0, mu=mu, phi=p, rate=r, n=n, seed=sd, file=f"n{n}_p{p}_r{r}_s{sd}.h5",
                                 sigma=s, sigma_err=noise * s))
    return pd.DataFrame(rows)


RATES = [1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2]
PHIS = [0.64, 0.65, 0.66, 0.67, 0.68, 0.70]


def test_the_sheared_jamming_density_is_where_the_collapse_and_the_yield_stress_put_it():
    sj = sheared_jamming(_table(PHIS, RATES, seeds=(1, 2)), ar=1.0, mu=0.0)
    assert sj.n == 1000
    # yield stresses only above phi_c, equal to |dphi|^a
    jammed = {p: v for p, v in sj.sigma_y.items() if v[0] > 2 * v[1]}
    assert set(jammed) == {0.67, 0.68, 0.70}
    for p, (sy, err) in jammed.items():
        assert sy == pytest.approx((p - PHI_C) ** A, rel=0.15), p
    y = sj.yield_fit
    assert abs(y.phi_c - PHI_C) < max(3 * y.phi_c_err, 2e-3), (y.phi_c, y.phi_c_err)
    c = sj.collapse
    assert abs(c.phi_c - PHI_C) < max(3 * c.phi_c_err, 2e-3) and c.a == pytest.approx(A, abs=0.15)
    phi_c, err, how = sj.phi_c
    assert how == "collapse" and phi_c == c.phi_c


def test_with_friction_phi_c_comes_from_the_yield_stress_alone():
    def hb(phi, rate):  # jammed curves only: sigma_y = 0.02 (phi - 0.58)^1.5 + c rate^0.4
        return 0.02 * (phi - 0.58) ** 1.5 + 0.01 * rate**0.4

    sj = sheared_jamming(_table([0.59, 0.60, 0.61, 0.62], RATES, mu=1.0, sigma=hb, noise=0.005), ar=1.0, mu=1.0)
    assert sj.collapse is None
    phi_c, err, how = sj.phi_c
    assert how == "yield stress" and abs(phi_c - 0.58) < max(3 * err, 2e-3), (phi_c, err)
    assert sj.yield_fit.exponent == pytest.approx(1.5, abs=0.3)


def test_without_a_yield_stress_there_is_no_sheared_phi_c_and_the_reason_is_given():
    def bagnold(phi, rate):
        return 50.0 * rate**2

    sj = sheared_jamming(_table([0.55, 0.56, 0.57], RATES, mu=1.0, sigma=bagnold), ar=1.0, mu=1.0)
    assert sj.phi_c is None and "yield stress" in sj.yield_fit


def test_the_sheared_phi_c_of_each_seed_and_their_spread():
    def hb_at(phi_c):
        def hb(phi, rate):
            return 0.02 * max(phi - phi_c, 0.0) ** 1.5 + 0.01 * rate**0.4
        return hb

    phis = [0.585, 0.59, 0.60, 0.61, 0.62]
    one = _table(phis, RATES, mu=1.0, sigma=hb_at(0.575), noise=0.005, seeds=(1,), seed=1)
    two = _table(phis, RATES, mu=1.0, sigma=hb_at(0.580), noise=0.005, seeds=(2,), seed=2)
    out = fits._sheared_phi_c_seeds(pd.concat([one, two], ignore_index=True), "t", ar=1.0, mu=1.0, n=1000)
    s1, s2 = out["t.seed1.phi_c"], out["t.seed2.phi_c"]
    assert abs(s1["value"] - 0.575) < max(3 * s1["error"], 2e-3), s1
    assert abs(s2["value"] - 0.580) < max(3 * s2["error"], 2e-3), s2
    both = out["t.phi_c_seeds"]
    assert both["value"] == pytest.approx((s1["value"] + s2["value"]) / 2)
    assert both["error"] == pytest.approx(abs(s1["value"] - s2["value"]) / 2)
    # One seed: nothing to spread.
    assert fits._sheared_phi_c_seeds(one, "t", ar=1.0, mu=1.0, n=1000) == {}


def test_contacts_are_extrapolated_to_phi_c_along_the_square_root():
    phi = np.arange(0.685, 0.7051, 0.005)
    z = 5.0 + 3.0 * np.sqrt(phi - 0.683)
    zc, err = fits.extrapolate_to_jamming(phi, z, 0.683)
    assert zc == pytest.approx(5.0, abs=1e-9) and err == pytest.approx(0.0, abs=1e-9)
    rng = np.random.default_rng(3)
    zn = z + 0.02 * rng.standard_normal(z.size)
    zc, err = fits.extrapolate_to_jamming(phi, zn, 0.683)
    assert err > 0 and abs(zc - 5.0) < 4 * err
    # the plain value at the lowest jammed stage lies above z_c: the extrapolation matters
    assert z[0] - 5.0 > 0.1
    # stages at or below phi_c are not used; one stage is not a line
    assert math.isnan(fits.extrapolate_to_jamming([0.68, 0.685], [4.0, 5.0], 0.683)[0])
    assert fits.extrapolate_to_jamming([0.69, 0.70], [5.5, 6.0], 0.683)[1] is None


def _cycle(phi_c, end_c, side_c, step=0.005):
    """Stages of a cycle 0.67 -> 0.705 -> 0.67 whose decompression branch unjams at phi_c."""
    up = np.round(np.arange(0.67, 0.7051, step), 6)
    down = up[-2::-1]
    phi = np.r_[up, down]
    comp = np.r_[np.ones(up.size), np.zeros(down.size)]
    d = np.clip(phi - phi_c, 0.0, None)
    jam = d > 0
    jam[: up.size] &= phi[: up.size] >= 0.69  # the compression branch jams late
    return {
        "phi": phi, "compressing": comp,
        "pressure": np.where(jam, 0.05 * d + 1e-7, 1e-9),
        "end_contacts_per_particle": np.where(jam, end_c + 4.0 * np.sqrt(d), 1.0),
        "side_contacts_per_particle": np.where(jam, side_c + 1.5 * np.sqrt(d), 0.3),
        "coordination_number_no_rattlers": np.where(jam, 6.0 + 5 * np.sqrt(d), 2.0),
        "converged": np.ones(phi.size),
    }


def test_several_seeds_of_a_cycle_are_each_reported_and_averaged():
    cycles = {1: (0.682, 5.0, 1.6), 2: (0.684, 5.2, 1.7), 3: (0.683, 5.1, 1.5)}
    cfg = {"compress": {"jammed_pressure": 1e-6, "phi_step": 0.005}}
    files = {f"c{s}.h5": types.SimpleNamespace(stages=_cycle(*v), config=cfg) for s, v in cycles.items()}
    compress = pd.DataFrame([dict(ar=0.1, mu=0.0, n=1000, seed=s, file=f"c{s}.h5", phi_c=v[0])
                             for s, v in cycles.items()])
    runs = Runs("synthetic", pd.DataFrame(columns=["ar", "mu", "phi", "rate", "n", "seed", "file"]), compress,
                files, [])
    out = fits._fit_compress_cycle(runs)
    for s, (pc, e, sd) in cycles.items():
        assert out[f"mu0_ar0.1.seed{s}.phi_c"]["value"] == pc
        assert out[f"mu0_ar0.1.seed{s}.end_contacts_at_phi_c"]["value"] == pytest.approx(e, abs=1e-9)
        assert out[f"mu0_ar0.1.seed{s}.side_contacts_at_phi_c"]["value"] == pytest.approx(sd, abs=1e-9)
    mean = out["mu0_ar0.1.end_contacts_at_phi_c"]
    assert mean["value"] == pytest.approx(5.1) and mean["error"] == pytest.approx(np.std([5.0, 5.2, 5.1], ddof=1) / math.sqrt(3))
    assert mean["seeds"] == 3
    assert out["mu0_ar0.1.phi_c"]["value"] == pytest.approx(0.683)
    # the spread of three phi_c (0.001) is below the steps' resolution: the error is not
    assert out["mu0_ar0.1.phi_c"]["error"] >= 0.0025 / math.sqrt(3)
    assert out["mu0_ar0.1.side_end_ratio_at_phi_c"]["value"] == pytest.approx(np.mean([1.6 / 5.0, 1.7 / 5.2, 1.5 / 5.1]))


def test_two_system_sizes_are_collapsed_apart_on_their_common_window():
    small = _table(PHIS, RATES, n=1000, seed=1)
    big = _table([0.65, 0.66, 0.67, 0.68], RATES[2:], n=4000, seed=2)
    runs = Runs("synthetic", pd.concat([small, big], ignore_index=True),
                pd.DataFrame(columns=["ar", "mu", "n", "seed", "file", "phi_c"]), {}, [])
    out = fits._fit_flow_curves(runs)
    # the main fit is the N = 1000 data alone (all its rates)
    assert out["collapse_phi_c"]["n"] == 1000 and abs(out["collapse_phi_c"]["value"] - PHI_C) < 3e-3
    for n in (1000, 4000):
        f = out[f"n{n}.window.collapse_phi_c"]
        assert f["n"] == n and "rates >= 0.001" in f["note"] and "0.65, 0.66, 0.67, 0.68" in f["note"]
        assert abs(f["value"] - PHI_C) < max(3 * f["error"], 3e-3), (n, f)
    # a figure draws one size only
    assert set(_shear(runs, "flow_curves")["n"]) == {1000}


def test_the_phi_c_figure_draws_the_sheared_jamming_densities():
    import matplotlib

    matplotlib.use("Agg")
    from spherocyl import figures

    def hb(phi, rate):
        return 0.2 * (phi - 0.58) ** 1.5 + 0.01 * rate**0.4 if phi > 0.58 else 50.0 * rate**2

    shear = pd.concat([_table(PHIS, RATES, seeds=(1,)),
                       _table([0.57, 0.59, 0.60, 0.61, 0.62], RATES, mu=1.0, sigma=hb, noise=0.005)],
                      ignore_index=True)
    runs = Runs("synthetic", shear, pd.DataFrame(columns=["ar", "mu", "n", "seed", "file", "phi_c"]), {}, [])
    fig = figures.draw("phi_c", runs)
    ax_y, ax_j = fig.axes[:2]
    sheared = [ln for ln in ax_j.get_lines() if ln.get_gid() == "sheared"]
    assert len(sheared) == 2  # one line per mu
    got = sorted(float(ln.get_ydata()[0]) for ln in sheared)
    for value, (mu, truth) in zip(got, ((1.0, 0.58), (0.0, PHI_C))):
        phi_c, err, _ = sheared_jamming(shear, ar=1.0, mu=mu).phi_c
        assert value == phi_c and abs(phi_c - truth) < 3 * err, (mu, phi_c, err)
    assert [ln for ln in ax_y.get_lines() if ln.get_gid() == "sigma_y"]


def test_a_jamming_density_at_the_bound_of_its_fit_is_refused():
    # every curve jammed with nearly the same yield stress: nothing fixes where it vanishes
    def flat(phi, rate):
        return 1e-3 * (1.0 + 0.5 * (phi - 0.60)) + 0.01 * rate**0.5

    sj = sheared_jamming(_table([0.60, 0.61, 0.62, 0.63], RATES, mu=1.0, sigma=flat, noise=0.003), ar=1.0, mu=1.0)
    assert isinstance(sj.yield_fit, str) and "bound" in sj.yield_fit, sj.yield_fit
    assert sj.phi_c is None
