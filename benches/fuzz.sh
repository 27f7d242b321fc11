#!/usr/bin/env bash
# The seeded fuzz tests with many more cases than CI runs: configuration values, files and
# flags (tests/fuzz.rs, proptest) and the Python boundary (tests/python/test_fuzz.py,
# hypothesis).
#
#   bash benches/fuzz.sh [CASES]     # default 20000 (Rust) and CASES/10 (Python)
set -euo pipefail
cd "$(dirname "$0")/.."
cases=${1:-20000}
SPHEROCYL_FUZZ_CASES=$cases cargo test --release --test fuzz
SPHEROCYL_FUZZ_CASES=$((cases / 10)) .venv/bin/python -m pytest tests/python/test_fuzz.py -q
