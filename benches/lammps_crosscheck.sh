#!/usr/bin/env bash
# Peer cross-check: the AR = 0 sheared sphere system (N = 1000 bidisperse, phi = 0.58, mu = 1,
# e = 0.7, dt = 0.01, rate 1e-3) run by spherocyl and by LAMMPS (22Jul2025, from its Python
# wheel, gran/hooke/history with gamma_n = c_n / m_eff, fix deform xy erate remap v) from the
# same initial state, one thread each, one after the other in this one call. Prints the shear
# stress, pressure (block means and errors) and particle-steps per second of both, side by side.
#
# Usage: bash benches/lammps_crosscheck.sh [TRANSIENT MEASURED] [OUT.json]
#   steps (default 100000 and 200000: strain 1 + 2); the table also goes to OUT.json if given.
#   REPEAT=k runs the pair k times, alternating (ours, LAMMPS, ours, ...), and compares the
#   best rate of each: on a shared machine one call's rates can differ by 1.5x from the next
#   call's (the stresses are the same every time: both runs are deterministic).
# Needs network access to PyPI the first time (the wheel goes into target/lammps-venv).
set -euo pipefail
cd "$(dirname "$0")/.."
transient=${1:-100000}
measured=${2:-200000}
json=${3:-}
repeat=${REPEAT:-1}
case "$repeat" in
  ''|*[!0-9]*|0) echo "REPEAT must be a whole number of runs, at least 1 (got '$repeat')" >&2; exit 2 ;;
esac
venv=target/lammps-venv
if [ ! -x "$venv/bin/lmp" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q "lammps[mpi]==2025.7.22.4.0"
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cargo build --release -q --example lammps_baseline
best_ours=0
best_theirs=0
for _ in $(seq "$repeat"); do
  ours=$(target/release/examples/lammps_baseline "$work" "$transient" "$measured" | awk '{print $2}')
  (cd "$work" && OMP_NUM_THREADS=1 "$OLDPWD/$venv/bin/lmp" -in in.shear > lammps.log)
  theirs=$(grep "Matom-step/s" "$work/lammps.log" | tail -1 | sed -E 's/.* ([0-9.]+) Matom-step\/s.*/\1/')e6
  best_ours=$(python3 -c "print(max($best_ours, $ours))")
  best_theirs=$(python3 -c "print(max($best_theirs, $theirs))")
done
python3 benches/lammps_compare.py "$work/spherocyl.dat" "$work/lammps.dat" \
  "$best_ours" "$best_theirs" "$transient" "$measured" ${json:+"$json"}
if [ "$repeat" -gt 1 ]; then
  echo "(particle-steps/s: the best of $repeat alternating runs of each)"
fi
