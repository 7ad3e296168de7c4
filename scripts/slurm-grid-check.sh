#!/usr/bin/env bash
# A grid on a real (one-node) Slurm: a 4-run grid submitted as a job array of 2 tasks must
# collect run folders equal, byte for byte, to the same grid trained here without Slurm.
#   scripts/slurm-grid-check.sh BINARY
# Stands up Slurm with scripts/slurm-local.sh (root), and stops the daemons it started.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=$(realpath "${1:?usage: $0 path/to/iterdiayn-gpu}")
tmp=$(mktemp -d)

bash scripts/slurm-local.sh start
trap 'bash scripts/slurm-local.sh stop; rm -rf "$tmp"' EXIT

args=(--env mountain-car --methods naive,diverse1 --seeds 0,1 --envs 2 --episodes 6
    --max-episode-steps 40 --hidden 16 --batch 16 --skills 3 --max-skills 5 --interval 2
    --min-rounds 1 --window 2 --device cpu --env-threads 1)
"$bin" grid "${args[@]}" --out "$tmp/local" 2>/dev/null
"$bin" grid "${args[@]}" --out "$tmp/cluster" --slurm --runs-per-task 2 --time 00:10:00 --cpus-per-task 1 \
    > "$tmp/submit"
# The command the grid printed, run as a user would, tells the job's id.
job=$(bash "$tmp/submit" | awk '{print $NF}')
echo "slurm-grid-check: submitted job $job: $(cat "$tmp/submit")" >&2
waited=0
while squeue -h -j "$job" 2>/dev/null | grep -q .; do
    if [ "$waited" -ge 180 ]; then
        echo "slurm-grid-check: job $job still queued or running after 180 s" >&2
        squeue >&2 || true
        exit 1
    fi
    sleep 1
    waited=$((waited + 1))
done

status=0
for task in 0 1; do
    if [ ! -s "$tmp/cluster/slurm-${job}_${task}.out" ]; then
        echo "slurm-grid-check: array task $task left no output" >&2
        status=1
    fi
done
runs=0
for dir in "$tmp/local"/*/; do
    name=$(basename "$dir")
    runs=$((runs + 1))
    for file in metrics.csv schedule.csv checkpoint.safetensors checkpoint.json config.toml replay.bin; do
        if ! cmp -s "$dir/$file" "$tmp/cluster/$name/$file"; then
            echo "slurm-grid-check: $name/$file differs between Slurm and the local grid" >&2
            status=1
        fi
    done
done
if [ "$runs" -ne 4 ]; then
    echo "slurm-grid-check: the local grid has $runs runs, not 4" >&2
    status=1
fi
if [ "$status" -ne 0 ]; then
    for out in "$tmp/cluster"/slurm-*.out; do
        echo "--- $out" >&2
        cat "$out" >&2
    done
    exit "$status"
fi
echo "slurm-grid-check: 4 runs in 2 array tasks equal the local grid, byte for byte (waited ${waited} s)" >&2
