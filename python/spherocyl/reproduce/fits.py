"""The fits: every number of the report, by figure, from the runs the figure is drawn from."""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from .. import analysis
from ..figures.alignment import _histogram_of
from ..figures.data import _average
from ..figures.jamming import _cycle_bound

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
    fr = _average(df[df["mu"] > 0], ["mu", "phi", "rate"], ["sigma", "pressure"])
    hb_sy, hb_phi, hb_err = [], [], []
    for (mu, phi), g in _curves(fr, ["mu", "phi"]):
        tag = f"mu{mu:g}_phi{phi:g}"
        rate, sig, err = g["rate"].to_numpy(float), g["sigma"].to_numpy(float), g["sigma_err"].to_numpy(float)
        le = analysis.local_exponent(rate, sig, window=2)
        out[f"{tag}.exponent_lowest_rate"] = _val(le.exponent[0] if le.exponent.size else math.nan,
                                                  note="d ln sigma / d ln rate between the two lowest rates")
        out[f"{tag}.exponent_max"] = _val(np.max(le.exponent) if le.exponent.size else math.nan,
                                          note="largest local exponent (> 2: shear thickening)")
        out[f"{tag}.onset_stress"] = _onset(rate, sig)
        try:
            with np.errstate(all="ignore"):
                e = np.where(np.isfinite(err) & (err > 0), err, 0.05 * sig)
                hb = analysis.fit_herschel_bulkley(rate, sig, e)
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
    try:
        e = f0["sigma_err"].to_numpy(float)
        s = f0["sigma"].to_numpy(float)
        e = np.where(np.isfinite(e) & (e > 0), e, 0.05 * s)
        fit = analysis.fit_scaling_collapse(f0["phi"], f0["rate"], s, sigma_err=e)
        out["collapse_phi_c"] = _val(fit.phi_c, fit.phi_c_err)
        out["collapse_a"] = _val(fit.a, fit.a_err)
        out["collapse_b"] = _val(fit.b, fit.b_err)
        out["collapse_hb_exponent_a_over_b"] = _val(fit.hb_exponent)
        out["collapse_viscosity_exponent_a_minus_2b"] = _val(fit.a - 2 * fit.b)
    except Exception as ex:
        out["collapse_phi_c"] = _fail(f"scaling collapse failed: {ex}")
    return out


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
        out[f"{tag}.onset_stress"] = _onset(rate, sig)
        out[f"{tag}.eta_max_over_eta0"] = _val(float(np.max(eta) / eta[0]),
                                               note="largest Bagnold viscosity / the lowest-rate one")
    return out


def _fit_phi_c(runs) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for row in runs.compress.sort_values(["mu", "ar"]).itertuples():
        key = f"mu{row.mu:g}_ar{row.ar:g}.phi_c"
        run = runs.files[row.file]
        step = float(run.config["compress"]["phi_step"])
        if math.isfinite(row.phi_c):
            out[key] = _val(row.phi_c, step / 2, note="error: half the phi step")
        else:
            out[key] = _fail(f"phi_c {_cycle_bound(run)} the cycle's range")
    return out


def _branches(st) -> tuple[np.ndarray, np.ndarray]:
    """Stage indices of the compression branch (increasing phi) and of the decompression
    branch starting at the top stage (decreasing phi), as the engine and the figures count them."""
    comp = st["compressing"] > 0
    up = np.flatnonzero(comp)
    return up, np.r_[up[-1:], np.flatnonzero(~comp)]


def _fit_compress_cycle(runs) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for row in runs.compress.itertuples():
        run = runs.files[row.file]
        st = run.stages
        thr = float(run.config["compress"]["jammed_pressure"])
        tag = f"mu{row.mu:g}_ar{row.ar:g}"
        step = float(run.config["compress"]["phi_step"])
        if math.isfinite(row.phi_c):
            out[f"{tag}.phi_c"] = _val(row.phi_c, step / 2, note="error: half the phi step")
        else:
            out[f"{tag}.phi_c"] = _fail(f"phi_c {_cycle_bound(run)} the cycle's range")
        up, down = _branches(st)
        jammed = st["pressure"][down] > thr
        if not jammed[0]:
            out[f"{tag}.end_contacts_at_jamming"] = _fail("the top of the cycle is not jammed")
            continue
        # the last jammed stage before the first unjammed one on the way down
        first_free = int(np.argmin(jammed)) if not jammed.all() else jammed.size
        k = down[first_free - 1]
        end, side = float(st["end_contacts_per_particle"][k]), float(st["side_contacts_per_particle"][k])
        out[f"{tag}.end_contacts_at_jamming"] = _val(end, phi=float(st["phi"][k]))
        out[f"{tag}.side_contacts_at_jamming"] = _val(side, phi=float(st["phi"][k]))
        kept = down[:first_free]
        ratios = np.asarray(analysis.side_end_ratio(st["side_contacts_per_particle"][kept],
                                                    st["end_contacts_per_particle"][kept]), float)
        out[f"{tag}.side_end_ratio_jammed"] = _val(float(np.mean(ratios)),
                                                   float(np.std(ratios, ddof=1)) if ratios.size > 1 else None,
                                                   note="mean over the jammed decompression stages (error: their spread)")
        out[f"{tag}.z_no_rattlers_at_jamming"] = _val(st["coordination_number_no_rattlers"][k], phi=float(st["phi"][k]))
        # the compression branch jams earlier (each stage relaxes for a bounded time)
        jam_up = st["pressure"][up] > thr
        if jam_up.any():
            k = up[int(np.argmax(jam_up))]
            out[f"{tag}.compression_jams_at"] = _val(st["phi"][k], note="first compression stage above the jammed pressure")
            out[f"{tag}.end_contacts_compression_jam"] = _val(st["end_contacts_per_particle"][k], phi=float(st["phi"][k]))
            out[f"{tag}.side_contacts_compression_jam"] = _val(st["side_contacts_per_particle"][k], phi=float(st["phi"][k]))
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
