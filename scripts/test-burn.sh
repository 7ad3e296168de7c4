#!/usr/bin/env bash
# burn's comparison, apart from the main tests because a cold build of burn takes about 20 minutes
# on 2 cores: our explicit gradients and our weights after three updates against burn's autodiff
# and optimiser on the same networks and inputs, and, with BENCH=1, burn's update timed beside ours.
#   bash scripts/test-burn.sh            # the tests (tests/burn.rs)
#   BENCH=1 bash scripts/test-burn.sh    # and `cargo bench -- update_burn`
set -euo pipefail
cd "$(dirname "$0")/.."
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
cargo clippy --release --workspace --all-targets --features burn -- -D warnings
cargo test --release --features burn --test burn
if [ "${BENCH:-0}" = 1 ]; then
    cargo bench --features burn --bench throughput -- update_burn
fi
