#!/usr/bin/env bash
# The whole test suite, named in one place: the README's quick start and .ci/run both call this.
# Needs the package installed with its test extra (pip install ".[test]").
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --release
python -m pytest -q
