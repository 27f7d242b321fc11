"""Reading a data folder: every complete run file under it, tabulated by its configuration,
and the selections and averages the figures draw from."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np

from ..errors import InvalidParameterError


class FigureDataError(InvalidParameterError):
    """The data folder holds no runs usable for the requested figure."""


def _key(x: float) -> float:
    """Grouping value of a configuration number (removes float noise)."""
    return float(round(float(x), 9))


@dataclass
class Runs:
    """The usable run files of a data folder, as tables (one row per run file)."""

    data_dir: str
    shear: Any  # pandas DataFrame
    compress: Any
    files: dict[str, Any]  # path -> RunFile
    skipped: list[str]


def load_runs(data_dir: str | os.PathLike) -> Runs:
    """Reads every complete run file under ``data_dir`` (recursively) with
    :func:`spherocyl.open` and tabulates it by its configuration.

    ``shear`` has one row per shear run: ``ar, mu, phi, rate, n, seed, file`` and the averaged
    results ``sigma, sigma_err, pressure, s2, s2_err, side, side_err, end, end_err, z``;
    ``compress`` one row per compression cycle: ``ar, mu, n, seed, file, phi_c``. Files that
    cannot be read, did not finish or come from another protocol (``pressure-shear``) are
    listed in ``skipped``. Raises
    :class:`FigureDataError` if the folder does not exist or holds no usable run file.
    """
    import pandas as pd

    from ..io import open as open_run

    data_dir = os.fspath(data_dir)
    if not os.path.isdir(data_dir):
        raise FigureDataError(f"data folder `{data_dir}` does not exist")
    paths = []
    for root, _dirs, names in os.walk(data_dir):
        paths += [os.path.join(root, n) for n in names if n.endswith(".h5")]
    paths.sort()
    shear_rows, compress_rows, files, skipped = [], [], {}, []

    def mean_err(results: dict, name: str) -> tuple[float, float]:
        v = results.get(name)
        if isinstance(v, tuple):
            return float(v[0]), float(v[1])
        if isinstance(v, (int, float)):
            return float(v), math.nan
        return math.nan, math.nan

    for p in paths:
        try:
            run = open_run(p)
        except Exception:  # not a run file, or being written
            skipped.append(p)
            continue
        if not run.complete:
            skipped.append(p)
            continue
        c = run.config
        base = {
            "ar": _key(c["system"]["aspect_ratio"]),
            "mu": _key(c["dynamics"]["mu"]),
            "n": int(c["system"]["n"]),
            "seed": int(c["system"]["seed"]),
            "file": p,
        }
        files[p] = run
        if run.protocol == "shear":
            row = dict(base, phi=_key(c["system"]["phi"]), rate=_key(c["dynamics"]["shear_rate"]))
            r = run.results
            row["sigma"], row["sigma_err"] = mean_err(r, "shear_stress")
            row["pressure"], row["pressure_err"] = mean_err(r, "pressure")
            row["s2"], row["s2_err"] = mean_err(r, "s2")
            row["side"], row["side_err"] = mean_err(r, "side_contacts_per_particle")
            row["end"], row["end_err"] = mean_err(r, "end_contacts_per_particle")
            row["z"], row["z_err"] = mean_err(r, "coordination_number")
            shear_rows.append(row)
        elif run.protocol == "compress":
            pc = run.results.get("jamming_density", math.nan)
            if not isinstance(pc, float):
                pc = math.nan
            compress_rows.append(dict(base, phi_c=pc))
        else:  # pressure-shear and future protocols: not used by these figures
            skipped.append(p)
    if not files:
        what = "no .h5 files" if not paths else f"no complete run file among {len(paths)} .h5 files"
        raise FigureDataError(f"data folder `{data_dir}` holds {what} (run with --quick to make a quick data set)")
    shear_cols = ["ar", "mu", "phi", "rate", "n", "seed", "file", "sigma", "sigma_err", "pressure",
                  "pressure_err", "s2", "s2_err", "side", "side_err", "end", "end_err", "z", "z_err"]
    return Runs(
        data_dir,
        pd.DataFrame(shear_rows, columns=shear_cols),
        pd.DataFrame(compress_rows, columns=["ar", "mu", "n", "seed", "file", "phi_c"]),
        files,
        skipped,
    )


def restrict(runs: Runs, files: Iterable[str | os.PathLike]) -> Runs:
    """The runs of ``runs`` whose file is one of ``files`` (a figure drawn from exactly the runs
    of its own sweep). Raises :class:`FigureDataError` if none is left."""
    keep = {os.path.normpath(os.fspath(f)) for f in files}
    norm = {p: os.path.normpath(p) for p in runs.files}
    picked = {p: r for p, r in runs.files.items() if norm[p] in keep}
    if not picked:
        raise FigureDataError(f"none of the {len(keep)} requested run files is a complete run in `{runs.data_dir}`")

    def sel(df):
        return df[df["file"].map(lambda p: norm.get(p) in keep)].reset_index(drop=True)

    return Runs(runs.data_dir, sel(runs.shear), sel(runs.compress), picked, runs.skipped)


def _average(df, keys: Sequence[str], values: Sequence[str]):
    """Mean over the runs (seeds) of each group; errors combined as the error of the mean:
    ``sqrt(sum err^2) / k``, or the standard error of the seeds' scatter if that is larger."""
    import pandas as pd

    rows = []
    for k, g in df.groupby(list(keys), sort=True):
        k = k if isinstance(k, tuple) else (k,)
        row = dict(zip(keys, k))
        row["runs"] = len(g)
        row["files"] = list(g["file"])
        for v in values:
            x = g[v].to_numpy(float)
            e = g[f"{v}_err"].to_numpy(float) if f"{v}_err" in g else np.full(len(g), np.nan)
            row[v] = float(np.mean(x))
            err = float(np.sqrt(np.sum(e**2)) / len(g))
            if len(g) > 1:
                err = max(err, float(np.std(x, ddof=1) / np.sqrt(len(g))))
            row[f"{v}_err"] = err
        rows.append(row)
    columns = list(keys) + ["runs", "files"] + [c for v in values for c in (v, f"{v}_err")]
    return pd.DataFrame(rows, columns=columns)


def main_n(df) -> int:
    """The system size most runs of a table have (the one figures and fits draw; runs of
    another N are kept for finite-size comparisons, never averaged with it); 0 for no runs."""
    return int(df["n"].mode().iloc[0]) if not df.empty else 0


def sigma_errors(df) -> np.ndarray:
    """The ``sigma_err`` column of averaged curves where it is a usable fit weight (finite,
    > 0), else 5% of ``sigma``."""
    s = df["sigma"].to_numpy(float)
    e = df["sigma_err"].to_numpy(float)
    with np.errstate(invalid="ignore"):
        return np.where(np.isfinite(e) & (e > 0), e, 0.05 * s)


def _shear(runs: Runs, what: str):
    """The shear runs a figure draws: those of :func:`main_n`."""
    if runs.shear.empty:
        raise FigureDataError(f"{what}: no complete shear runs in `{runs.data_dir}`")
    df = runs.shear
    return df[df["n"] == main_n(df)]


def _pick(values: Iterable[float], wanted: float | None, what: str) -> tuple[float, str | None]:
    """The available value nearest to ``wanted`` (the largest if ``wanted`` is None), and a note
    when it is not ``wanted`` itself."""
    vals = sorted(set(float(v) for v in values))
    if not vals:
        raise FigureDataError(f"no runs with any {what}")
    if wanted is None:
        return vals[-1], None
    best = min(vals, key=lambda v: (abs(v - wanted), v))
    note = None if abs(best - wanted) < 1e-9 else f"no {what} = {wanted:g} runs; showing {what} = {best:g}"
    return best, note
