#!/usr/bin/env bash
# Runs every test of the project, installing first what the tests need.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo fmt --all --check
cargo clippy --release --workspace --all-targets -- -D warnings
# Tests build with optimisation (see [profile.test]); benches compile and run once as tests.
cargo test --release --workspace --all-targets
cargo test --release --workspace --doc
