#!/usr/bin/env bash
# A real training run's loop rate beside `bench`'s for the same settings, on the CPU: the bench,
# then a baseline run stopped with SIGINT after SECONDS, then the bench again; prints both
# benches' loop steps/s, the run's charts/sps every 1,000 steps from 2,000 on, their medians and
# the ratio. Paper sizes; needs a release build (with --features mujoco for hopper).
#   bash scripts/run-vs-bench.sh ENV COPIES [SECONDS]      # e.g. bipedal-walker 8 170
set -euo pipefail
cd "$(dirname "$0")/.."
env="$1" copies="$2" seconds="${3:-170}"
bin=target/release/iterdiayn-gpu
out=$(mktemp -d)
bench() { "$bin" bench --env "$env" --envs "$copies" --device cpu --json --seconds 8 2>/dev/null; }
before=$(bench)
timeout -s INT "$seconds" "$bin" train --env "$env" --envs "$copies" --method baseline --episodes 300 \
    --device cpu --checkpoint-every 0 --no-tensorboard --out "$out/run" >/dev/null 2>&1 || true
after=$(bench)
python3 - "$before" "$after" "$out/run/log.jsonl" <<'PY'
import json, statistics, sys
benches = [json.loads(b)["loop_steps_per_sec"] for b in sys.argv[1:3]]
rows = [json.loads(l) for l in open(sys.argv[3])]
sps = [r["charts/sps"] for r in rows if "charts/sps" in r and r["env_steps"] >= 2000 and r["env_steps"] % 1000 == 0]
run, bench = statistics.median(sps), statistics.median(benches)
print("bench loop steps/s:", ", ".join(f"{b:.1f}" for b in benches))
print("run charts/sps:", ", ".join(f"{s:.1f}" for s in sps))
print(f"median run {run:.1f}, median bench {bench:.1f}, run / bench {run / bench:.2f}")
PY
rm -rf "$out"
