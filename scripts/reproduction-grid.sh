#!/usr/bin/env bash
# The paper's two tables at the published settings (paper/hopper.toml, then
# paper/bipedal-walker.toml), trained in the background at the lowest priority by a binary built
# once from a tagged commit, outside the work tree, so that other work goes on beside it:
#
#   bash scripts/reproduction-grid.sh [TAG] [ROOT]        # start, or go on where it stopped
#   bash scripts/reproduction-grid.sh --collect [ROOT]    # copy finished runs' small files
#
# ROOT (default /work/repro) holds the checkout of TAG (src/), its build (target/), the binary
# (bin/iterdiayn-gpu) and the two grid folders (grids/hopper, grids/bipedal-walker). The same
# command continues a stopped grid: finished runs are left alone, stopped ones resume from their
# checkpoints. `--collect` copies every finished run's config.toml, provenance.toml,
# metrics.csv, schedule.csv and log.jsonl into docs/reproduction/runs/<env>/<run>/ of this
# checkout (never checkpoints or replay), for committing.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"

if [ "${1:-}" = "--collect" ]; then
    root="${2:-/work/repro}"
    for env in hopper bipedal-walker; do
        grid="$root/grids/$env"
        [ -f "$grid/grid.toml" ] || continue
        for run in "$grid"/*/; do
            run="${run%/}"
            name="$(basename "$run")"
            # Finished: the log's end event (a run writes it once its last round is on disk).
            grep -q '"event":"end"' "$run/log.jsonl" 2>/dev/null || continue
            out="$here/docs/reproduction/runs/$env/$name"
            mkdir -p "$out"
            for f in config.toml provenance.toml metrics.csv schedule.csv log.jsonl; do
                [ -f "$run/$f" ] && cp "$run/$f" "$out/$f"
            done
            echo "$out"
        done
        cp "$grid/grid.toml" "$here/docs/reproduction/runs/$env/grid.toml" 2>/dev/null || true
    done
    exit 0
fi

# The commit the reproduction binary is built from (tag repro-2); a checkout without the tag
# (a fresh clone, a new machine) builds the same commit by its hash.
tag="${1:-repro-2}"
root="${2:-/work/repro}"
commit="7746f621ceec961485be3fc915fa5773eef52963"
. "$here/scripts/pinned-binary.sh"
lower_session_priority
pinned_binary "$here" "$tag" "$commit" "$root" mujoco,box2d
exe="$root/bin/iterdiayn-gpu"
mkdir -p "$root/grids"
cd "$root/src"
for env in hopper bipedal-walker; do
    grid="$root/grids/$env"
    committed="$here/docs/reproduction/runs/$env"
    # On a machine that lost the grid folder, its finished runs come back from their committed
    # small files, which the grid recognises as finished.
    if [ ! -f "$grid/grid.toml" ] && [ -f "$committed/grid.toml" ]; then
        mkdir -p "$grid"
        cp "$committed/grid.toml" "$grid/grid.toml"
        for run in "$committed"/*/; do
            cp -r "${run%/}" "$grid/"
        done
    fi
    if [ -f "$grid/grid.toml" ]; then
        nice -n 19 "$exe" grid "$grid"
    else
        nice -n 19 "$exe" grid --plan "paper/$env.toml" --out "$grid" --device cpu
    fi
done
