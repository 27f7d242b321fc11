"""The fits: every number of the report, by figure, from the runs the figure is drawn from."""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np
import pandas as pd

from .. import analysis
from ..figures.alignment import _histogram_of
from ..figures.data import _average, main_n, sigma_errors
from ..figures.jamming import _cycle_bound, collapse_of, sheared_jamming

#: Rates per slope of the thickening onset (:func:`spherocyl.analysis.thickening_onset_stress`):
#: the budgets have two or three rates per decade, so neighbouring rates.
ONSET_WINDOW = 2


def _num(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _val(value: Any, error: Any = None, **extra: Any) -> dict[str, Any]:
    d: dict[str, Any] = {"value": _num(value)}
    if error is not None:
        d["error"] = _num(error)
    d.update(extra)
    return d


def _fail(reason: str, optional: bool = False) -> dict[str, Any]:
    """A number that could not be had. ``optional``: a detection whose absence is an answer
    (no thickening onset on a curve that does not thicken), not a failed fit."""
    d: dict[str, Any] = {"value": None, "reason": reason}
    if optional:
        d["optional"] = True
    return d


def _onset(rate, sigma) -> dict[str, Any]:
    """The thickening onset stress of one flow curve, or why there is none."""
    s0 = analysis.thickening_onset_stress(rate, sigma, window=ONSET_WINDOW)
    if math.isfinite(s0):
        return _val(s0)
    e = analysis.local_exponent(rate, sigma, window=ONSET_WINDOW).exponent
    thr = analysis.BAGNOLD_EXPONENT + 0.1
    if e.size and e[0] > thr:
        why = f"local exponent {e[0]:.2f} > {thr:g} already at the lowest rates: the onset lies below the data"
    else:
        top = f"{np.max(e):.2f}" if e.size else "undefined"
        why = f"no thickening: the local exponent (at most {top}) never rises above {thr:g}"
    return _fail(why, optional=True)


def _curves(df, keys: list[str]):
    for k, g in df.groupby(keys):
        yield (k if isinstance(k, tuple) else (k,)), g.sort_values("rate")


def _fit_flow_curves(runs) -> dict[str, Any]:
    out: dict[str, Any] = {}
    df = runs.shear
    n_main = main_n(df)
    others = df[df["n"] != n_main]
    df = df[df["n"] == n_main]
    fr = _average(df[df["mu"] > 0], ["mu", "phi", "rate"], ["sigma", "pressure"])
    hb_sy, hb_phi, hb_err = [], [], []
    for (mu, phi), g in _curves(fr, ["mu", "phi"]):
        tag = f"mu{mu:g}_phi{phi:g}"
        rate, sig = g["rate"].to_numpy(float), g["sigma"].to_numpy(float)
        le = analysis.local_exponent(rate, sig, window=2)
        out[f"{tag}.exponent_lowest_rate"] = _val(le.exponent[0] if le.exponent.size else math.nan,
                                                  note="d ln sigma / d ln rate between the two lowest rates")
        out[f"{tag}.exponent_max"] = _val(np.max(le.exponent) if le.exponent.size else math.nan,
                                          note="largest local exponent (> 2: shear thickening)")
        out[f"{tag}.onset_stress"] = _onset(rate, sig)
        try:
            with np.errstate(all="ignore"):
                hb = analysis.fit_herschel_bulkley(rate, sig, sigma_errors(g))
            out[f"{tag}.hb_sigma_y"] = _val(hb.sigma_y, hb.sigma_y_err)
            out[f"{tag}.hb_exponent"] = _val(hb.exponent, hb.exponent_err)
            if hb.sigma_y > 2 * hb.sigma_y_err:  # a yield stress, not a fit at its bound 0
                hb_sy.append(hb.sigma_y)
                hb_err.append(hb.sigma_y_err)
                hb_phi.append(phi)
        except Exception as ex:  # a curve the HB law does not fit
            out[f"{tag}.hb_sigma_y"] = _fail(f"Herschel-Bulkley fit failed: {ex}")
    # the onset stress relative to the yield stress of the densest frictional curve
    if hb_sy:
        k = int(np.argmax(hb_phi))
        onsets = [v["value"] for key, v in out.items() if key.endswith(".onset_stress") and v["value"]]
        if onsets:
            out["onset_over_yield"] = _val(min(onsets) / hb_sy[k],
                                           note=f"smallest onset stress / sigma_y at phi = {hb_phi[k]:g}")
        else:
            out["onset_over_yield"] = _fail("no flow curve with a thickening onset", optional=True)
        try:
            jf = analysis.jamming_density_from_flow_curves(hb_phi, hb_sy, hb_err)
            out["frictional_phi_c_from_yield_stress"] = _val(jf.phi_c, jf.phi_c_err, exponent=_num(jf.exponent))
        except Exception as ex:
            out["frictional_phi_c_from_yield_stress"] = _fail(str(ex), optional=True)
    f0 = _average(df[df["mu"] == 0], ["phi", "rate"], ["sigma"])
    for (phi,), g in _curves(f0, ["phi"]):
        le = analysis.local_exponent(g["rate"].to_numpy(float), g["sigma"].to_numpy(float), window=2)
        if le.exponent.size:
            out[f"mu0_phi{phi:g}.exponent_max"] = _val(np.max(le.exponent),
                                                       note="largest local exponent (> 2: shear thickening)")
    out.update(_collapse(f0, "", n=n_main))
    # the spread between seeds: one collapse per seed
    seeds = sorted(set(df[df["mu"] == 0]["seed"]))
    if len(seeds) > 1:
        for sd in seeds:
            one = _average(df[(df["mu"] == 0) & (df["seed"] == sd)], ["phi", "rate"], ["sigma"])
            out.update(_collapse(one, f"seed{sd}.", n=n_main))
    # finite size: every N on the volume fractions and rates they all have
    if not others.empty:
        f_all = pd.concat([df, others])
        f_all = f_all[f_all["mu"] == 0]
        ns = sorted(set(f_all["n"]))
        common_phi = set.intersection(*(set(f_all[f_all["n"] == k]["phi"]) for k in ns))
        rate_min = max(f_all[f_all["n"] == k]["rate"].min() for k in ns)
        win = f_all[f_all["phi"].isin(common_phi) & (f_all["rate"] >= rate_min * (1 - 1e-9))]
        for k in ns:
            one = _average(win[win["n"] == k], ["phi", "rate"], ["sigma"])
            out.update(_collapse(one, f"n{k}.window.", n=k,
                                 note=f"phi {', '.join(f'{p:g}' for p in sorted(common_phi))}, rates >= {rate_min:g}"))
    return out


def _collapse(f0, prefix: str, *, n: int, note: str | None = None) -> dict[str, Any]:
    """The frictionless scaling collapse of the averaged flow curves ``f0`` as fit entries
    (``{prefix}collapse_phi_c`` ...), or why it failed."""
    extra = {"n": n} if note is None else {"n": n, "note": note}
    try:
        fit = collapse_of(f0)
    except Exception as ex:
        return {f"{prefix}collapse_phi_c": _fail(f"scaling collapse failed: {ex}")}
    # x = a/b and a - 2b with their errors from the covariance of (phi_c, a, b)
    ga = np.array([0.0, 1.0 / fit.b, -fit.a / fit.b**2])
    gb = np.array([0.0, 1.0, -2.0])
    return {
        f"{prefix}collapse_phi_c": _val(fit.phi_c, fit.phi_c_err, **extra),
        f"{prefix}collapse_a": _val(fit.a, fit.a_err),
        f"{prefix}collapse_b": _val(fit.b, fit.b_err),
        f"{prefix}collapse_hb_exponent_a_over_b": _val(fit.hb_exponent, math.sqrt(max(ga @ fit.cov @ ga, 0.0))),
        f"{prefix}collapse_viscosity_exponent_a_minus_2b": _val(fit.a - 2 * fit.b,
                                                                math.sqrt(max(gb @ fit.cov @ gb, 0.0))),
        f"{prefix}collapse_spread": _val(fit.spread, note="rms deviation of ln sigma from the master curves"),
    }


def _fit_s2(runs) -> dict[str, Any]:
    out: dict[str, Any] = {}
    df = _average(runs.shear, ["mu", "phi", "rate"], ["s2"])
    for (mu, phi), g in _curves(df, ["mu", "phi"]):
        lo, hi = g.iloc[0], g.iloc[-1]
        out[f"mu{mu:g}_phi{phi:g}.s2_lowest_rate"] = _val(lo["s2"], lo["s2_err"], rate=float(lo["rate"]))
        out[f"mu{mu:g}_phi{phi:g}.s2_highest_rate"] = _val(hi["s2"], hi["s2_err"], rate=float(hi["rate"]))
    return out


def _fit_beta_xy(runs) -> dict[str, Any]:
    out: dict[str, Any] = {}
    df = runs.shear
    for mu, sub in df.groupby("mu"):
        phi = sub["phi"].min()
        sub = sub[sub["phi"] == phi]
        rate = sub["rate"].min()
        sub = sub[sub["rate"] == rate]
        hists = [_histogram_of(runs.files[f]) for f in sub["file"]]
        c = hists[0][0]
        d = np.mean([h for _, h in hists], axis=0)
        peak = analysis.beta_xy_peak(c, d)
        tag = f"mu{mu:g}"
        out[f"{tag}.peak_angle_deg"] = _val(peak, phi=float(phi), rate=float(rate))
        out[f"{tag}.peak_over_isotropic"] = _val(float(np.max(d)) * 180.0,
                                                 note="largest P(beta_xy) per degree times 180")
    return out


def _fit_r_con(runs) -> dict[str, Any]:
    out: dict[str, Any] = {}
    df = _average(runs.shear, ["mu", "phi", "rate"], ["side", "end"])
    for (mu, phi), g in _curves(df, ["mu", "phi"]):
        tag = f"mu{mu:g}_phi{phi:g}"
        for label, row in (("lowest_rate", g.iloc[0]), ("highest_rate", g.iloc[-1])):
            side, end = float(row["side"]), float(row["end"])
            r = analysis.side_end_ratio(side, end)  # inf without end contacts: no value
            rerr = r * math.hypot(row["side_err"] / side, row["end_err"] / end) if side > 0 and end > 0 else None
            out[f"{tag}.r_con_{label}"] = _val(r, rerr, rate=float(row["rate"]))
            out[f"{tag}.side_fraction_{label}"] = _val(side / (side + end) if side + end > 0 else math.nan,
                                                       rate=float(row["rate"]))
        if len(g) > 2:  # the whole curve, to see whether it levels off
            for row in g.itertuples():
                side, end = float(row.side), float(row.end)
                r = analysis.side_end_ratio(side, end)
                rerr = r * math.hypot(row.side_err / side, row.end_err / end) if side > 0 and end > 0 else None
                out[f"{tag}.r_con_rate{row.rate:g}"] = _val(r, rerr, runs=int(row.runs))
    return out


def select_matched_viscosity(runs, reference_ar: float = 1.0) -> tuple[list[str], dict[str, Any]]:
    """For the viscosity figure: per aspect ratio, the volume fraction whose low-rate viscosity
    ``eta_0 = sigma / rate^2`` at the lowest rate is nearest (in ln) to the reference curve's
    (the aspect ratio nearest ``reference_ar``, its lowest volume fraction). Returns the files
    of the chosen curves and the choice, per AR."""
    df = _average(runs.shear, ["ar", "phi", "rate"], ["sigma"])
    lowest = df.sort_values("rate").groupby(["ar", "phi"]).first().reset_index()
    lowest["eta0"] = lowest["sigma"] / lowest["rate"] ** 2
    ars = sorted(set(lowest["ar"]))
    ref_ar = min(ars, key=lambda a: abs(a - reference_ar))
    ref = lowest[lowest["ar"] == ref_ar].sort_values("phi").iloc[0]
    target = math.log(ref["eta0"])
    chosen: dict[str, Any] = {}
    keep = []
    for a in ars:
        g = lowest[(lowest["ar"] == a) & (lowest["eta0"] > 0)]
        if a == ref_ar:
            best = ref
        else:
            best = g.iloc[int(np.argmin(np.abs(np.log(g["eta0"].to_numpy(float)) - target)))]
        chosen[f"ar{a:g}.phi"] = _val(best["phi"])
        chosen[f"ar{a:g}.eta0"] = _val(best["eta0"], rate=float(best["rate"]))
        keep += list(runs.shear[(runs.shear["ar"] == a) & (runs.shear["phi"] == best["phi"])]["file"])
    return keep, chosen


def _fit_eta_sigma(runs) -> dict[str, Any]:
    out: dict[str, Any] = {}
    df = _average(runs.shear, ["ar", "phi", "rate"], ["sigma"])
    for (ar, phi), g in _curves(df, ["ar", "phi"]):
        rate, sig = g["rate"].to_numpy(float), g["sigma"].to_numpy(float)
        eta = sig / rate**2
        tag = f"ar{ar:g}_phi{phi:g}"
        out[f"{tag}.eta0"] = _val(eta[0], float(g["sigma_err"].iloc[0]) / rate[0] ** 2, rate=float(rate[0]),
                                  runs=int(g["runs"].iloc[0]), note="Bagnold viscosity at the lowest rate")
        out[f"{tag}.onset_stress"] = _onset(rate, sig)
        out[f"{tag}.eta_max_over_eta0"] = _val(float(np.max(eta) / eta[0]),
                                               note="largest Bagnold viscosity / the lowest-rate one")
        # the same numbers seed by seed: their spread is the error of the averaged curve's
        sub = runs.shear[(runs.shear["ar"] == ar) & (runs.shear["phi"] == phi)]
        seeds = sorted(set(sub["seed"]))
        if len(seeds) > 1:
            onsets, ratios = [], []
            for sd in seeds:
                one = sub[sub["seed"] == sd].sort_values("rate")
                r1, s1 = one["rate"].to_numpy(float), one["sigma"].to_numpy(float)
                if r1.size != rate.size:
                    continue
                onsets.append(analysis.thickening_onset_stress(r1, s1, window=ONSET_WINDOW))
                e1 = s1 / r1**2
                ratios.append(float(np.max(e1) / e1[0]))
            found = int(np.isfinite(onsets).sum())
            out[f"{tag}.onset_stress_seeds"] = (
                _val(*_spread(onsets), found=found, of=len(onsets),
                     note="mean and standard error over the seeds that have an onset")
                if found else _fail(f"none of the {len(onsets)} seeds' curves has an onset", optional=True))
            out[f"{tag}.eta_max_over_eta0_seeds"] = _val(*_spread(ratios), of=len(ratios),
                                                         note="mean and standard error over the seeds")
    return out


def _spread(values) -> tuple[float, float | None]:
    """Mean and standard error of the finite values (None for the error with fewer than 2)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], float)
    if v.size == 0:
        return math.nan, None
    return float(np.mean(v)), (float(np.std(v, ddof=1) / math.sqrt(v.size)) if v.size > 1 else None)


def _fit_phi_c(runs) -> dict[str, Any]:
    """Isotropic phi_c of each (mu, AR) cycle (the mean over seeds), and with shear runs the
    sheared one (``sheared.mu<m>_ar<a>.*``: from the vanishing yield stress and, without
    friction, from the scaling collapse)."""
    out: dict[str, Any] = {}
    for (mu, ar), g in runs.compress.groupby(["mu", "ar"], sort=True):
        key = f"mu{mu:g}_ar{ar:g}.phi_c"
        run = runs.files[g["file"].iloc[0]]
        step = float(run.config["compress"]["phi_step"])
        v = g["phi_c"].to_numpy(float)
        v = v[np.isfinite(v)]
        if v.size:
            err = step / 2 / math.sqrt(v.size)
            if v.size > 1:
                err = max(err, float(np.std(v, ddof=1) / math.sqrt(v.size)))
            out[key] = _val(float(np.mean(v)), err, seeds=int(v.size),
                            note="error: half the phi step, or the seeds' standard error if larger")
        else:
            out[key] = _fail(f"phi_c {_cycle_bound(run)} the cycle's range")
    for (mu, ar), _g in runs.shear.groupby(["mu", "ar"], sort=True):
        tag = f"sheared.mu{mu:g}_ar{ar:g}"
        sj = sheared_jamming(runs.shear, ar=ar, mu=mu)
        for phi, (sy, se) in sorted(sj.sigma_y.items()):
            out[f"{tag}.sigma_y_phi{phi:g}"] = _val(sy, se)
        if isinstance(sj.yield_fit, str):
            out[f"{tag}.phi_c_yield_stress"] = _fail(sj.yield_fit)
        else:
            out[f"{tag}.phi_c_yield_stress"] = _val(sj.yield_fit.phi_c, sj.yield_fit.phi_c_err,
                                                    exponent=_num(sj.yield_fit.exponent),
                                                    curves=int(sj.yield_fit.n_points))
        if sj.collapse is not None:
            if isinstance(sj.collapse, str):
                out[f"{tag}.phi_c_collapse"] = _fail(sj.collapse)
            else:
                out[f"{tag}.phi_c_collapse"] = _val(sj.collapse.phi_c, sj.collapse.phi_c_err,
                                                    a=_num(sj.collapse.a), b=_num(sj.collapse.b))
        best = sj.phi_c
        out[f"{tag}.phi_c"] = _val(best[0], best[1], method=best[2]) if best else _fail(
            "neither the yield stress nor the collapse gives phi_c", optional=True)
        out.update(_sheared_phi_c_seeds(runs.shear, tag, ar=ar, mu=mu, n=sj.n))
    return out


def _sheared_phi_c_seeds(shear, tag: str, *, ar: float, mu: float, n: int) -> dict[str, Any]:
    """The sheared phi_c of each seed on its own (``<tag>.seed<k>.phi_c``, each from the curves
    that seed has) and their mean and standard error (``<tag>.phi_c_seeds``), where this (AR, mu)
    has runs of more than one seed."""
    out: dict[str, Any] = {}
    sub = shear[(shear["ar"] == ar) & (shear["mu"] == mu) & (shear["n"] == n)]
    seeds = sorted(int(s) for s in sub["seed"].unique())
    if len(seeds) < 2:
        return out
    found = []
    for seed in seeds:
        best = sheared_jamming(sub[sub["seed"] == seed], ar=ar, mu=mu, n=n).phi_c
        if best:
            out[f"{tag}.seed{seed}.phi_c"] = _val(best[0], best[1], method=best[2])
            found.append(best[0])
        else:
            out[f"{tag}.seed{seed}.phi_c"] = _fail(
                "neither the yield stress nor the collapse gives phi_c", optional=True)
    if len(found) >= 2:
        out[f"{tag}.phi_c_seeds"] = _val(*_spread(found), found=len(found), of=len(seeds),
                                         note="mean and standard error over the seeds that give phi_c")
    else:
        out[f"{tag}.phi_c_seeds"] = _fail(f"{len(found)} of {len(seeds)} seeds give phi_c (2 needed)",
                                          optional=True)
    return out


def _branches(st) -> tuple[np.ndarray, np.ndarray]:
    """Stage indices of the compression branch (increasing phi) and of the decompression
    branch starting at the top stage (decreasing phi), as the engine and the figures count them."""
    comp = st["compressing"] > 0
    up = np.flatnonzero(comp)
    return up, np.r_[up[-1:], np.flatnonzero(~comp)]


def extrapolate_to_jamming(phi, counts, phi_c: float) -> tuple[float, float | None]:
    """Contacts per particle at ``phi_c`` from jammed stages above it: the least-squares line
    ``z = z_c + A sqrt(phi - phi_c)`` (the square-root rise of the contact number above
    jamming) through ``(phi, counts)``, all with ``phi > phi_c``. Returns ``(z_c, error)``: the
    error from the residual scatter with 3 or more stages, None with 2; NaN with fewer."""
    x = np.asarray(phi, float) - phi_c
    y = np.asarray(counts, float)
    keep = (x > 0) & np.isfinite(y)
    x, y = np.sqrt(x[keep]), y[keep]
    if x.size < 2:
        return math.nan, None
    a = np.column_stack([np.ones_like(x), x])
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    if x.size < 3:
        return float(coef[0]), None
    resid = y - a @ coef
    s2 = float(resid @ resid) / (x.size - 2)
    cov = s2 * np.linalg.inv(a.T @ a)
    return float(coef[0]), float(math.sqrt(cov[0, 0]))


def _cycle_numbers(run, phi_c: float) -> dict[str, Any]:
    """The contact numbers of one cycle (the entries of :func:`_fit_compress_cycle` without
    their AR/mu tag), or ``{"end_contacts_at_jamming": failure}``."""
    out: dict[str, Any] = {}
    st = run.stages
    thr = float(run.config["compress"]["jammed_pressure"])
    up, down = _branches(st)
    jammed = st["pressure"][down] > thr
    if "converged" in st:
        conv = np.asarray(st["converged"]) > 0
        out["stages_in_force_balance"] = _val(int(conv.sum()), of=int(conv.size),
                                              jammed_not_balanced=int((~conv & (st["pressure"] > thr)).sum()))
    if not jammed[0]:
        out["end_contacts_at_jamming"] = _fail("the top of the cycle is not jammed")
        return out
    # the last jammed stage before the first unjammed one on the way down
    first_free = int(np.argmin(jammed)) if not jammed.all() else jammed.size
    k = down[first_free - 1]
    end, side = float(st["end_contacts_per_particle"][k]), float(st["side_contacts_per_particle"][k])
    out["end_contacts_at_jamming"] = _val(end, phi=float(st["phi"][k]))
    out["side_contacts_at_jamming"] = _val(side, phi=float(st["phi"][k]))
    kept = down[:first_free]
    ratios = np.asarray(analysis.side_end_ratio(st["side_contacts_per_particle"][kept],
                                                st["end_contacts_per_particle"][kept]), float)
    out["side_end_ratio_jammed"] = _val(float(np.mean(ratios)),
                                        float(np.std(ratios, ddof=1)) if ratios.size > 1 else None,
                                        note="mean over the jammed decompression stages (error: their spread)")
    out["z_no_rattlers_at_jamming"] = _val(st["coordination_number_no_rattlers"][k], phi=float(st["phi"][k]))
    if math.isfinite(phi_c):
        ph = st["phi"][kept]
        zs = {}
        for name, what in (("end_contacts_per_particle", "end"), ("side_contacts_per_particle", "side")):
            zc, ze = extrapolate_to_jamming(ph, st[name][kept], phi_c)
            zs[what] = zc
            out[f"{what}_contacts_at_phi_c"] = (
                _val(zc, ze, stages=int(kept.size),
                     note="z_c + A sqrt(phi - phi_c) through the jammed decompression stages")
                if math.isfinite(zc) else
                _fail(f"{kept.size} jammed decompression stage(s) above phi_c: 2 needed to extrapolate",
                      optional=True))
        if math.isfinite(zs["end"]) and math.isfinite(zs["side"]) and zs["end"] > 0:
            out["side_end_ratio_at_phi_c"] = _val(zs["side"] / zs["end"])
    # the compression branch jams earlier (each stage relaxes for a bounded time)
    jam_up = st["pressure"][up] > thr
    if jam_up.any():
        k = up[int(np.argmax(jam_up))]
        out["compression_jams_at"] = _val(st["phi"][k], note="first compression stage above the jammed pressure")
        out["end_contacts_compression_jam"] = _val(st["end_contacts_per_particle"][k], phi=float(st["phi"][k]))
        out["side_contacts_compression_jam"] = _val(st["side_contacts_per_particle"][k], phi=float(st["phi"][k]))
    return out


def _fit_compress_cycle(runs) -> dict[str, Any]:
    """Per (mu, AR): phi_c and the contact numbers of the cycle; with several seeds, each
    seed's under ``seed<k>.`` and their mean and standard error under the plain names."""
    out: dict[str, Any] = {}
    for (mu, ar), g in runs.compress.groupby(["mu", "ar"], sort=True):
        tag = f"mu{mu:g}_ar{ar:g}"
        per_seed = []
        for row in g.sort_values("seed").itertuples():
            run = runs.files[row.file]
            step = float(run.config["compress"]["phi_step"])
            one: dict[str, Any] = {}
            if math.isfinite(row.phi_c):
                one["phi_c"] = _val(row.phi_c, step / 2, note="error: half the phi step")
            else:
                one["phi_c"] = _fail(f"phi_c {_cycle_bound(run)} the cycle's range")
            one.update(_cycle_numbers(run, float(row.phi_c)))
            per_seed.append((int(row.seed), one))
        if len(per_seed) == 1:
            out.update({f"{tag}.{k}": v for k, v in per_seed[0][1].items()})
            continue
        for sd, one in per_seed:
            out.update({f"{tag}.seed{sd}.{k}": v for k, v in one.items()})
        names = dict.fromkeys(k for _, one in per_seed for k in one)
        for k in names:
            vals = [one[k]["value"] for _, one in per_seed if k in one and one[k].get("value") is not None]
            if not vals:
                first = next(one[k] for _, one in per_seed if k in one)
                out[f"{tag}.{k}"] = _fail(f"no seed has a value ({first.get('reason', '')})",
                                          optional=bool(first.get("optional")))
                continue
            m, e = _spread(vals)
            if k == "phi_c" and e is not None:  # never below the resolution of the steps
                e = max(e, per_seed[0][1]["phi_c"]["error"] / math.sqrt(len(vals)))
            out[f"{tag}.{k}"] = _val(m, e, seeds=len(vals), note="mean and standard error over the seeds")
    return out


def _fit_snapshot(runs) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for row in runs.shear.sort_values("ar").itertuples():
        out[f"ar{row.ar:g}_phi{row.phi:g}_rate{row.rate:g}.s2"] = _val(row.s2, row.s2_err)
    return out


_FITS: dict[str, Callable[[Any], dict[str, Any]]] = {
    "flow_curves": _fit_flow_curves,
    "s2": _fit_s2,
    "beta_xy": _fit_beta_xy,
    "r_con": _fit_r_con,
    "eta_sigma": _fit_eta_sigma,
    "phi_c": _fit_phi_c,
    "compress_cycle": _fit_compress_cycle,
    "snapshot": _fit_snapshot,
}
