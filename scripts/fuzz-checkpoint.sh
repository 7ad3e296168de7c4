#!/usr/bin/env bash
# The checkpoint reader under libFuzzer: any bytes as checkpoint.json and checkpoint.safetensors
# must load or be refused, never panic, abort or exhaust memory. It starts from a real checkpoint
# (a tiny mountain-car run's), installs cargo-fuzz and the nightly toolchain it needs when
# missing, and stops after SECONDS (default 300). A crash leaves its input under
# fuzz/artifacts/checkpoint/; `cargo +nightly fuzz run checkpoint FILE` replays it.
#   bash scripts/fuzz-checkpoint.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-300}"
case "$seconds" in '' | *[!0-9]*) echo "SECONDS must be a whole number, not '$seconds'" >&2; exit 2 ;; esac
rustup toolchain list | grep -q '^nightly' || rustup toolchain install nightly --profile minimal
command -v cargo-fuzz > /dev/null || cargo install cargo-fuzz --locked
corpus=fuzz/corpus/checkpoint
if [ -z "$(ls -A "$corpus" 2> /dev/null)" ]; then
    mkdir -p "$corpus"
    run="$(mktemp -d)/run"
    cargo run --release --no-default-features --quiet -- train --env mountain-car --envs 2 --episodes 2 \
        --max-episode-steps 20 --hidden 8 --batch 8 --skills 2 --max-skills 3 --no-tensorboard --out "$run"
    # The target's input: checkpoint.json's length (four little-endian bytes), it, the weights.
    python3 - "$run" "$corpus/seed" << 'PY'
import pathlib, struct, sys
run, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
json, weights = (run / "checkpoint.json").read_bytes(), (run / "checkpoint.safetensors").read_bytes()
out.write_bytes(struct.pack("<I", len(json)) + json + weights)
PY
fi
# -rss_limit_mb: an input that makes the reader allocate past 2 GB counts as a crash.
cargo +nightly fuzz run --fuzz-dir fuzz checkpoint "$corpus" -- \
    -max_total_time="$seconds" -rss_limit_mb=2048 -max_len=1048576
