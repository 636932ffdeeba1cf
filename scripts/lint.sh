#!/usr/bin/env bash
# The format and lint gates .ci/run applies before the tests (fast; ruff comes with the test extra).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all --check
cargo clippy --workspace --all-targets --release -- -D warnings
ruff check python tests bench
ruff format --check python tests bench
