#!/usr/bin/env bash
# Skill discovery on the MuJoCo suite at DIAYN's own length, trained in the background over
# several working sessions by binaries built once from tagged commits outside the work tree:
#
#   bash scripts/suite-long-run.sh [ROOT]             # start, or go on where they stopped
#   bash scripts/suite-long-run.sh --render [ROOT]    # each finished run's contact sheet and table
#
# The runs:
# - HalfCheetah-v5 at the settings of DIAYN's own script for it (50 skills, the discriminator on
#   the whole observation with x left out, α 0.1, 10,000 episodes of 1,000 steps: 10M steps),
#   with networks of 128 and half an update per step, which these two cores allow (700-1,300
#   steps a second here, as the machine's load goes).
# - Ant-v5 with ten skills and the discriminator on x and y (the contact forces left out of the
#   observation), its episodes running on past unhealthy states (--terminate-when-unhealthy
#   false), 3,000 episodes: whether more skills than four, with no episode a skill can end early,
#   walk off. Stopped at round 1,816 (runs/ant-xy-10-on, tag suite-2) with its discriminator near
#   chance, as docs/environments.md reports, and out of this list; `train --resume` with the
#   suite-2 binary goes on from it.
# - The same Ant run with α tuned towards the target entropy −|A| (--auto-alpha) instead of DIAYN's
#   fixed 0.1: whether the fixed weight's entropy, which every skill is paid alike, is what keeps
#   the ten skills' states together.
# - HalfCheetah with the discriminator on the forward speed (observation index 8), seeds 1 and 2
#   beside docs/environments.md's seed 0 (whose three of four skills run): how often it runs.
# The unfinished runs train side by side: one run's products are too small to gain much from a
# second core, so two runs step nearly twice as many steps as one. Each run names the tag its
# binary is built from: suite-1's checkout, build and binary are in ROOT (default /work/suite) as
# src/, target/ and bin/iterdiayn-gpu; a later tag's in ROOT/TAG/. The runs are in ROOT/runs, each
# with NAME.log (its progress) and NAME.tag beside it. The same command continues a stopped run
# from its checkpoint; stop them with SIGTERM
# (`pkill -TERM -f "/work/suite/.*iterdiayn-gpu train"`), which
# writes a checkpoint first.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
. "$here/scripts/pinned-binary.sh"
lower_session_priority

# A tag's commit (a checkout without the tag builds the same commit by its hash) and the folder of
# its build. suite-1: the binary of the suite runs in docs/environments.md; suite-2: with
# --terminate-when-unhealthy.
commit_of() {
    case "$1" in
        suite-1) echo 55a9ed596e304ba9e649ef74e67dbc1cb3941a15 ;;
        suite-2) echo 2ef13735c334d271d32ec39a8512209641ac848a ;;
        *) echo "no commit is known for tag $1" >&2; return 1 ;;
    esac
}
folder_of() {
    if [ "$1" = suite-1 ]; then echo "$root"; else echo "$root/$1"; fi
}

if [ "${1:-}" = "--render" ]; then
    root="${2:-/work/suite}"
    for run in "$root"/runs/*/; do
        run="${run%/}"
        grep -q '"event":"end"' "$run/log.jsonl" 2>/dev/null || continue
        name="$(basename "$run")"
        exe="$(folder_of "$(cat "$run.tag" 2>/dev/null || echo suite-1)")/bin/iterdiayn-gpu"
        nice -n 19 "$exe" render "$run" --all-skills --out "$root/videos/$name"
        nice -n 19 "$exe" table --eval --eval-episodes 2 "$run"
    done
    exit 0
fi

root="${1:-/work/suite}"
mkdir -p "$root/runs"

# tag, name, then the run's flags.
runs=(
    "suite-1 half-cheetah-diayn --env half-cheetah --method baseline --skills 50 --max-skills 50
     --alpha 0.1 --hidden 128 --batch 128 --envs 8 --updates-per-step 0.5 --episodes 10000
     --checkpoint-every 50 --device cpu"
    "suite-2 half-cheetah-vx-seed-1 --env half-cheetah --disc-features 8 --method baseline --skills 4
     --max-skills 4 --hidden 128 --batch 128 --envs 8 --episodes 1500 --updates-per-step 0.5
     --checkpoint-every 50 --device cpu --seed 1"
    "suite-2 half-cheetah-vx-seed-2 --env half-cheetah --disc-features 8 --method baseline --skills 4
     --max-skills 4 --hidden 128 --batch 128 --envs 8 --episodes 1500 --updates-per-step 0.5
     --checkpoint-every 50 --device cpu --seed 2"
    "suite-2 ant-xy-10-auto-alpha --env ant --exclude-current-positions false --contact-forces false
     --terminate-when-unhealthy false --disc-features xy --method baseline --skills 10
     --max-skills 10 --auto-alpha --hidden 128 --batch 128 --envs 8 --updates-per-step 0.5
     --episodes 3000 --checkpoint-every 50 --device cpu"
)
# A SIGTERM to this script reaches the runs too, which checkpoint and stop.
trap 'kill -TERM $(jobs -p) 2>/dev/null' TERM INT
for spec in "${runs[@]}"; do
    read -r -a words <<<"$(echo $spec)"
    tag="${words[0]}" name="${words[1]}"
    out="runs/$name"
    if grep -q '"event":"end"' "$root/$out/log.jsonl" 2>/dev/null; then
        echo "$name: finished"
        continue
    fi
    # Each run is built for (if its binary is not there yet) and started in the background, so that
    # a run whose binary exists trains while the next one's builds.
    (
        folder="$(folder_of "$tag")"
        pinned_binary "$here" "$tag" "$(commit_of "$tag")" "$folder" mujoco >"$root/$out.build.log" 2>&1
        cd "$root"
        echo "$tag" >"$out.tag"
        if [ -f "$out/config.toml" ]; then
            exec nice -n 19 "$folder/bin/iterdiayn-gpu" train --resume "$out" >>"$out.log" 2>&1
        else
            exec nice -n 19 "$folder/bin/iterdiayn-gpu" train "${words[@]:2}" --out "$out" >>"$out.log" 2>&1
        fi
    ) &
done
wait || true
wait
for spec in "${runs[@]}"; do
    read -r -a words <<<"$(echo $spec)"
    tail -n 1 "$root/runs/${words[1]}.log" 2>/dev/null | sed "s|^|${words[1]}: |"
done
