"""Compares the stress samples of spherocyl and LAMMPS (see lammps_crosscheck.sh).

Arguments: spherocyl.dat (step sigma p), lammps.dat (fix ave/time: step pxy pxx pyy pzz),
the two particle-steps per second, the transient and measured steps, and optionally a JSON
file for the table. Means and errors are block averages over 10 blocks (standard error of
the block means); the difference is given in units of the combined error.
"""

import json
import math
import sys


def blocks(x, k=10):
    n = len(x) // k
    means = [sum(x[i * n:(i + 1) * n]) / n for i in range(k)]
    m = sum(means) / k
    var = sum((b - m) ** 2 for b in means) / (k - 1)
    return m, math.sqrt(var / k)


def read(path, cols, after):
    """Columns ``cols`` of the rows whose step (column 0) is after step ``after``."""
    rows = []
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            r = [float(v) for v in line.split()]
            if r[0] > after:
                rows.append(r)
    return [[r[c] for r in rows] for c in cols]


def main(argv):
    ours_path, theirs_path, ours_rate, theirs_rate, transient, measured = argv[:6]
    # LAMMPS also samples the first step of the measured run; both keep the steps after it
    sig_o, p_o = read(ours_path, [1, 2], int(transient))
    pxy, pxx, pyy, pzz = read(theirs_path, [1, 2, 3, 4], int(transient))
    sig_t = [-v for v in pxy]
    p_t = [(a + b + c) / 3 for a, b, c in zip(pxx, pyy, pzz)]
    table = {"transient_steps": int(transient), "measured_steps": int(measured),
             "samples": {"spherocyl": len(sig_o), "lammps": len(sig_t)}}
    print(f"AR = 0 spheres, N = 1000, phi = 0.58, mu = 1, rate 1e-3, {transient} + {measured} steps, "
          f"{len(sig_o)} / {len(sig_t)} samples")
    print(f"{'':22s}{'spherocyl':>24s}{'LAMMPS':>24s}{'difference / error':>20s}")
    for name, a, b in (("shear stress", sig_o, sig_t), ("pressure", p_o, p_t)):
        (ma, ea), (mb, eb) = blocks(a), blocks(b)
        z = (ma - mb) / math.hypot(ea, eb)
        table[name] = {"spherocyl": [ma, ea], "lammps": [mb, eb], "difference_over_error": z}
        print(f"{name:22s}{ma:>14.5e} ± {ea:7.1e}{mb:>14.5e} ± {eb:7.1e}{z:>20.2f}")
    ro, rt = float(ours_rate), float(theirs_rate)
    table["particle_steps_per_second"] = {"spherocyl": ro, "lammps": rt, "ratio": ro / rt}
    print(f"{'particle-steps/s':22s}{ro:>24.4e}{rt:>24.4e}{'ratio ' + format(ro / rt, '.2f'):>20s}")
    if len(argv) > 6:
        with open(argv[6], "w") as f:
            json.dump(table, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1:])
