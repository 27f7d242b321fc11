#!/usr/bin/env bash
# Times spherocyl and LAMMPS (22Jul2025, from its Python wheel) on the same N = 1000 AR = 0
# sheared sphere system, one thread each, in one run, and prints the ratio.
# Usage: bash benches/lammps_baseline.sh   (needs network access to PyPI the first time)
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/lammps-venv
if [ ! -x "$venv/bin/lmp" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q "lammps[mpi]==2025.7.22.4.0"
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
ours=$(cargo run --release -q --example lammps_baseline -- "$work")
echo "$ours"
(cd "$work" && OMP_NUM_THREADS=1 "$OLDPWD/$venv/bin/lmp" -in in.shear > lammps.log)
theirs=$(grep "Matom-step/s" "$work/lammps.log" | tail -1 | sed -E 's/.* ([0-9.]+) Matom-step\/s.*/\1/')
echo "LAMMPS    ${theirs}e6 particle-steps/s"
python3 -c "import sys; o=float('${ours}'.split()[1]); t=float('${theirs}')*1e6; print(f'ratio spherocyl / LAMMPS = {o/t:.2f}')"
