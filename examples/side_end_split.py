"""Side and end contacts of compression cycles under a stricter split than MODEL.md's.

MODEL.md counts a contact as a side contact of particle i when its closest spine point is
strictly inside the spine. Here a contact whose closest point lies within a margin of a spine
end (a fraction of the half length) counts as an end contact instead, for each jammed stage of
the decompression branch; margin 0 reproduces the engine's counts. Also printed: where along
the spine the side contacts sit (10% and 50% quantiles of |s| / (L/2); uniform would give 0.1
and 0.5). docs/reproduction.md uses it on the targeted budget's AR = 0.1 cycles:

    python examples/side_end_split.py paper-targeted/runs/compress_ar0.1_mu0_*.h5
"""

import argparse

import numpy as np

import spherocyl

MARGINS = (0.0, 0.05, 0.1, 0.2, 0.3)


def spine_fractions(snap, c):
    """|s| / (L/2) of each contact's point on the spines of i and of j, and whether the engine
    counted it as a side contact of that particle: two (fraction, side) pairs of arrays."""
    out = []
    r_i = snap.positions[c["i"]]
    for who, side, origin in (("i", "side_i", r_i), ("j", "side_j", r_i - c["branch"])):
        idx = c[who]
        s = np.abs(np.einsum("ij,ij->i", c["point"] - origin, snap.axes[idx])) / (0.5 * snap.lengths[idx])
        out.append((s, c[side].astype(bool)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+", help="compression-cycle run files")
    ap.add_argument("--jammed-pressure", type=float, default=1e-6)
    a = ap.parse_args()
    print("file  phi  margin  side/particle  end/particle  side/end")
    for path in a.files:
        run = spherocyl.open(path)
        st, n = run.stages, run.config["system"]["n"]
        for k in range(len(st["phi"])):
            if st["compressing"][k] > 0 or st["pressure"][k] <= a.jammed_pressure:
                continue
            pairs = spine_fractions(run.snapshot(k), run.contacts(k))
            for m in MARGINS:
                side = sum(int(np.sum(sd & (s < 1 - m))) for s, sd in pairs)
                total = sum(s.size for s, _ in pairs)
                print(f"{path}  {st['phi'][k]:.3f}  {m:.2f}  {side / n:.3f}  {(total - side) / n:.3f}  "
                      f"{side / (total - side):.3f}")
            q = np.quantile(np.concatenate([s[sd] for s, sd in pairs]), [0.1, 0.5])
            print(f"{path}  {st['phi'][k]:.3f}  side contacts at |s|/(L/2): 10% {q[0]:.3f}, median {q[1]:.3f}")


if __name__ == "__main__":
    main()
