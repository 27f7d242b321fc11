#!/usr/bin/env bash
# Times spherocyl and LAMMPS (22Jul2025, from its Python wheel) on the same N = 1000 AR = 0
# sheared sphere system, one thread each, in one run, and prints the ratio: the short form
# (5000 + 10000 steps) of lammps_crosscheck.sh, which also compares the stresses.
# Usage: bash benches/lammps_baseline.sh   (needs network access to PyPI the first time)
exec bash "$(dirname "$0")/lammps_crosscheck.sh" 5000 10000 "$@"
