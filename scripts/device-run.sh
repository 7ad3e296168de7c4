#!/usr/bin/env bash
# The GPU check for a lent machine, on the executables of scripts/device-prepare.sh: the adapter,
# the GPU tests, a short training run on the GPU, two runs side by side against one alone and a
# grid of two methods in one pass against its runs alone,
# each kernel's device time in one update at P = 1 and P = 15, the whole training loop of one
# run and of fifteen, and the update benchmarks (ours at P = 1 and P = 15, the host's recording
# time, burn's wgpu path, the CPU beside them), then the verdict on the three speed targets
# (verdict.txt). Each result is a file under $OUT; a step that fails or runs out of time does not
# stop the others.
#   bash scripts/device-run.sh            (on the device: run with carry ["target/device"])
set -uo pipefail
cd "$(dirname "$0")/.."
out="${OUT:-target/device-out}"
bin=$(mktemp -d)
mkdir -p "$out"
for f in target/device/*.gz; do
    name=$(basename "$f" .gz)
    gunzip -c "$f" >"$bin/$name"
    chmod +x "$bin/$name"
done
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"

step() {
    local name=$1 limit=$2
    shift 2
    local t0=$SECONDS
    timeout "$limit" "$@" >"$out/$name.txt" 2>&1
    echo "$name: exit $? in $((SECONDS - t0)) s" | tee -a "$out/summary.txt"
}

{ nvidia-smi; nproc; uname -a; } >"$out/machine.txt" 2>&1
step devices 60 "$bin/iterdiayn-gpu" devices
# The whole-run tests call the CLI at its build path; the short runs below replace them here.
step gpu-tests 120 env CI=true "$bin/gpu-tests" --skip a_gpu_run_is_the_cpu_run_up_to_rounding \
    --skip runs_side_by_side_on_the_gpu
tiny=(train --env mountain-car --device gpu --envs 4 --skills 3 --episodes 8 --max-episode-steps 40
    --hidden 32 --batch 32)
step train-gpu 60 "$bin/iterdiayn-gpu" "${tiny[@]}" --seed 5 --out "$out/run-gpu"
# Two runs side by side against the second alone: the same files, byte for byte.
side_by_side() {
    local m=(--method envinformed --min-rounds 2 --max-skills 6)
    "$bin/iterdiayn-gpu" "${tiny[@]}" "${m[@]}" --seed 5 --runs 2 --out "$out/runs-2" &&
        "$bin/iterdiayn-gpu" "${tiny[@]}" "${m[@]}" --seed 6 --out "$out/run-6" &&
        for f in metrics.csv schedule.csv checkpoint.safetensors; do
            cmp "$out/runs-2/seed-6/$f" "$out/run-6/$f" && echo "$f: the same"
        done
}
step train-gpu-side-by-side 90 bash -c "$(declare -p bin out tiny); $(declare -f side_by_side); side_by_side"
# A grid of two methods × two seeds in one pass against two of its runs alone.
grid_check() {
    "$bin/iterdiayn-gpu" grid "${tiny[@]:1}" --methods naive,diverse1 --seeds 0,1 --interval 2 \
        --min-rounds 1 --window 2 --out "$out/grid" &&
        for run in naive__seed-1 diverse1__seed-0; do
            "$bin/iterdiayn-gpu" train --config "$out/grid/$run/config.toml" --out "$out/alone-$run" &&
                for f in metrics.csv schedule.csv checkpoint.safetensors; do
                    cmp "$out/grid/$run/$f" "$out/alone-$run/$f" && echo "$run/$f: the same"
                done
        done
}
step grid-gpu 90 bash -c "$(declare -p bin out tiny); $(declare -f grid_check); grid_check"
# BipedalWalker's sizes (observation 24, action 4) with the paper's hidden 300 and batch 256.
# Each product kernel alone as well, to choose between them on this GPU.
for runs in 1 15; do
    for product in auto small tiled; do
        step "kernels-p$runs-$product" 45 "$bin/iterdiayn-gpu" bench --env bipedal-walker --device gpu \
            --seconds 1 --runs "$runs" --kernels --gpu-product "$product"
    done
done
# The whole training loop (64 copies a run, updates included) of one run and of fifteen.
for runs in 1 15; do
    step "loop-p$runs" 60 "$bin/iterdiayn-gpu" bench --env bipedal-walker --device gpu --envs 64 \
        --seconds 2 --runs "$runs"
done
# Criterion's estimates go under $OUT, where scripts/device-verdict.py reads them. Each update
# benchmark first trains its agent (2,000 steps here, to fit the step's time; the CPU's fifteen
# runs a tenth of that).
export CRITERION_HOME="$out/criterion" BENCH_WARMUP_STEPS=2000
step bench-ours 200 "$bin/throughput" --bench 'update_runs/' --noplot
step bench-burn 150 "$bin/throughput" --bench 'update_burn/wgpu' --noplot
step bench-cpu 45 "$bin/throughput" --bench 'update/cpu_paper_sizes' --noplot
grep -h -A2 -E "^update" "$out"/bench-*.txt | grep -E "update|time:|thrpt:" >"$out/bench-times.txt" || true
# The three targets, each PASS, FAIL or missing, with the figures behind it.
step verdict 10 python3 scripts/device-verdict.py "$CRITERION_HOME"
cat "$out/summary.txt" "$out/verdict.txt"
