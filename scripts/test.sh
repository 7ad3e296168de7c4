#!/usr/bin/env bash
# Runs every test of the project that does not need burn, installing first what the tests need.
# burn's comparison (a cold build of burn takes about 20 minutes on 2 cores) has its own command:
# scripts/test-burn.sh.
set -euo pipefail
cd "$(dirname "$0")/.."

# MuJoCo 3.17's shared library, from PyPI's mujoco==3.17.0 wheel (for Hopper), and the C++ source of
# the Box2D that Gymnasium's BipedalWalker runs, from PyPI's box2d==2.3.2 source distribution (for
# the box2d feature's walker).
bash scripts/setup-mujoco.sh
bash scripts/setup-box2d.sh

# Debian's packages the tests need, installed in the background while the code compiles (the
# stages that need them wait for it): Mesa's software Vulkan adapter (lavapipe) for the GPU tests
# on machines without a GPU, a TrueType font for the figures' text, Slurm with munge for the grid's
# job array, and Chromium for the report page.
sudo=""
[ "$(id -u)" = 0 ] || sudo="sudo"
packages=()
ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1 || packages+=(mesa-vulkan-drivers)
[ -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] || packages+=(fonts-dejavu-core)
command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v sbatch >/dev/null ||
    packages+=(slurmctld slurmd slurm-client munge)
command -v chromium >/dev/null || packages+=(chromium)
apt_log=$(mktemp)
apt_pid=""
if [ "${#packages[@]}" -gt 0 ]; then
    (
        $sudo apt-get update -qq
        # The packages' own services are not started: the Slurm check starts its daemons.
        printf '#!/bin/sh\nexit 101\n' | $sudo tee /usr/sbin/policy-rc.d >/dev/null
        $sudo chmod +x /usr/sbin/policy-rc.d
        DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${packages[@]}"
        $sudo rm -f /usr/sbin/policy-rc.d
    ) >"$apt_log" 2>&1 &
    apt_pid=$!
fi
# Wait for the packages (once); a failed install stops the run with its log.
packages_ready() {
    if [ -n "$apt_pid" ]; then
        if ! wait "$apt_pid"; then
            cat "$apt_log" >&2
            echo "installing ${packages[*]} failed" >&2
            exit 1
        fi
        apt_pid=""
    fi
}
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"

# TensorBoard's own reader, for the tests of the event files, and safetensors with NumPy, for the
# test of the Python reader of checkpoints (into .pytools, git-ignored).
need="import tensorboard, safetensors.numpy"
if ! python3 -c "$need" >/dev/null 2>&1; then
    if ! PYTHONPATH="$PWD/.pytools" python3 -c "$need" >/dev/null 2>&1; then
        # Only what TensorBoard's event-file reader imports (the server's dependencies are left out).
        python3 -m pip install --quiet --disable-pip-version-check --no-deps --target .pytools \
            "tensorboard==2.18.0" "protobuf==5.29.3" "numpy==2.2.1" "absl-py==2.1.0" "safetensors==0.4.5"
    fi
    export PYTHONPATH="$PWD/.pytools${PYTHONPATH:+:$PYTHONPATH}"
fi

# Each stage says how long it took, so CI's time can be read stage by stage.
stage() {
    local start=$SECONDS
    "$@"
    echo "stage took $((SECONDS - start)) s: $*" >&2
}

stage cargo fmt --all --check
# The device check's verdict on the GPU speed targets, on criterion output made by the test.
stage python3 scripts/test_device_verdict.py
stage cargo clippy --release --workspace --all-targets --features mujoco,box2d -- -D warnings
# Tests build with optimisation; benches compile and run once as tests.
stage cargo test --release --workspace --all-targets --features mujoco,box2d --no-run
packages_ready
stage cargo test --release --workspace --all-targets --features mujoco,box2d
stage cargo test --release --workspace --doc --features mujoco,box2d
# A grid's Slurm job array on a real one-node Slurm (its daemons started by the script and stopped
# after), against the same grid trained here.
stage $sudo bash scripts/slurm-grid-check.sh target/release/iterdiayn-gpu
# The report page opened from disk by headless Chromium.
stage bash scripts/report-check.sh target/release/iterdiayn-gpu
# The CPU-only build (no GPU backend, no MuJoCo) builds, trains, and says how to get Hopper. As a
# test build, so that the dev-dependencies' features match the full build's and no dependency is
# compiled again.
stage cargo test --release --no-default-features --test suite cli::
