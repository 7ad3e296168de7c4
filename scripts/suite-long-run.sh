#!/usr/bin/env bash
# Skill discovery on the MuJoCo suite at DIAYN's own length, trained in the background over
# several working sessions by a binary built once from a tagged commit outside the work tree:
#
#   bash scripts/suite-long-run.sh [TAG] [ROOT]        # start, or go on where it stopped
#   bash scripts/suite-long-run.sh --render [ROOT]     # each finished run's contact sheet and table
#
# The run is HalfCheetah-v5 at the settings of DIAYN's own script for it (50 skills, the
# discriminator on the whole observation with x left out, α 0.1, 10,000 episodes of 1,000 steps:
# 10M steps), with networks of 128 and half an update per step, which these two cores allow
# (about 1,300 steps a second alone here, so two to three hours). Beside it, Ant-v5 with ten
# skills and the discriminator on x and y (the contact forces left out of the observation, as LSD
# and METRA run it), 6,000 episodes: whether more skills than four push Ant's skills to walk off.
# The unfinished runs train side by side, one a core. ROOT (default /work/suite) holds the
# checkout of TAG (src/), its build (target/), the binary (bin/iterdiayn-gpu) and the runs
# (runs/). The same command continues a stopped run from its checkpoint; stop it with SIGTERM
# (`pkill -TERM -f "/work/suite/bin/iterdiayn-gpu train"`), which writes a checkpoint first.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"

if [ "${1:-}" = "--render" ]; then
    root="${2:-/work/suite}"
    for run in "$root"/runs/*/; do
        run="${run%/}"
        grep -q '"event":"end"' "$run/log.jsonl" 2>/dev/null || continue
        name="$(basename "$run")"
        nice -n 19 "$root/bin/iterdiayn-gpu" render "$run" --all-skills --out "$root/videos/$name"
        nice -n 19 "$root/bin/iterdiayn-gpu" table --eval --eval-episodes 2 "$run"
    done
    exit 0
fi

# The commit the binary is built from (tag suite-1: the binary of the suite runs in
# docs/environments.md); a checkout without the tag builds the same commit by its hash.
tag="${1:-suite-1}"
root="${2:-/work/suite}"
commit="55a9ed596e304ba9e649ef74e67dbc1cb3941a15"
. "$here/scripts/pinned-binary.sh"
pinned_binary "$here" "$tag" "$commit" "$root" mujoco
exe="$root/bin/iterdiayn-gpu"
mkdir -p "$root/runs"
cd "$root"

# name, then the run's flags.
runs=(
    "half-cheetah-diayn --env half-cheetah --method baseline --skills 50 --max-skills 50 --alpha 0.1
     --hidden 128 --batch 128 --envs 8 --updates-per-step 0.5 --episodes 10000 --checkpoint-every 50
     --device cpu"
    "ant-xy-10 --env ant --exclude-current-positions false --contact-forces false --disc-features xy
     --method baseline --skills 10 --max-skills 10 --hidden 128 --batch 128 --envs 8
     --updates-per-step 0.5 --episodes 6000 --checkpoint-every 50 --device cpu"
)
for spec in "${runs[@]}"; do
    read -r -a words <<<"$(echo $spec)"
    name="${words[0]}"
    out="runs/$name"
    if grep -q '"event":"end"' "$out/log.jsonl" 2>/dev/null; then
        echo "$name: finished"
    elif [ -f "$out/config.toml" ]; then
        nice -n 19 "$exe" train --resume "$out" >> "$out.log" 2>&1 &
    else
        nice -n 19 "$exe" train "${words[@]:1}" --out "$out" >> "$out.log" 2>&1 &
    fi
done
# A SIGTERM to this script reaches the runs too, which checkpoint and stop.
trap 'kill -TERM $(jobs -p) 2>/dev/null' TERM INT
wait || true
wait
for spec in "${runs[@]}"; do
    name="${spec%% *}"
    tail -n 1 "runs/$name.log" 2>/dev/null | sed "s|^|$name: |"
done
