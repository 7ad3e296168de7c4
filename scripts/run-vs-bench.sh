#!/usr/bin/env bash
# A real training run's loop rate beside `bench`'s for the same settings, on the CPU, in
# alternating segments so that each part of the run is compared with benches of the same minutes:
# bench, run SECONDS (stopped with SIGINT), bench, the run resumed for SECONDS, bench, … SEGMENTS
# times. Each segment's rate is the median of its `charts/sps` (one reading every 1,000 steps; the
# first of each segment, which holds the start or resume, and those before 2,000 steps left out);
# each is divided by the mean of the two benches around it. Prints every bench, every segment and
# the median of the segments' ratios. Paper sizes; needs a release build (with --features mujoco
# for hopper).
#   bash scripts/run-vs-bench.sh ENV COPIES [SEGMENTS] [SECONDS]    # e.g. hopper 1 4 45
set -euo pipefail
cd "$(dirname "$0")/.."
env="$1" copies="$2" segments="${3:-4}" seconds="${4:-45}"
bin=target/release/iterdiayn-gpu
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
bench() { "$bin" bench --env "$env" --envs "$copies" --device cpu --json --seconds 8 2>/dev/null >>"$out/benches.jsonl"; }
train() { timeout -s INT "$seconds" "$bin" "$@" >/dev/null 2>&1 || true; }
bench
train train --env "$env" --envs "$copies" --method baseline --episodes 1000000 --device cpu \
    --checkpoint-every 0 --no-tensorboard --out "$out/run"
bench
for _ in $(seq 2 "$segments"); do
    train train --resume "$out/run"
    bench
done
python3 - "$out/benches.jsonl" "$out/run/log.jsonl" <<'PY'
import json, statistics, sys
benches = [json.loads(l)["loop_steps_per_sec"] for l in open(sys.argv[1])]
rows = [json.loads(l) for l in open(sys.argv[2])]
# Segments: the run's own start, then each resume.
segments, current = [], None
for r in rows:
    if r.get("event") in ("start", "resume"):
        current = []
        segments.append(current)
    elif "charts/sps" in r and current is not None:
        current.append(r)
ratios, rates = [], []
print("bench loop steps/s:", ", ".join(f"{b:.1f}" for b in benches))
for i, seg in enumerate(segments):
    sps = [r["charts/sps"] for r in seg[1:] if r["env_steps"] >= 2000]
    if not sps or i + 1 >= len(benches):
        print(f"segment {i + 1}: too short to measure")
        continue
    rate, around = statistics.median(sps), (benches[i] + benches[i + 1]) / 2
    rates.append(rate)
    ratios.append(rate / around)
    print(f"segment {i + 1}: charts/sps {', '.join(f'{s:.1f}' for s in sps)}; median {rate:.1f}, "
          f"benches around it {around:.1f}, ratio {rate / around:.2f}")
if not ratios:
    sys.exit("no segment was long enough: give more SECONDS")
print(f"median run {statistics.median(rates):.1f}, median bench {statistics.median(benches):.1f}, "
      f"median of the segments' run / bench {statistics.median(ratios):.2f}")
PY
