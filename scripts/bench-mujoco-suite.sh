#!/usr/bin/env bash
# The MuJoCo suite's steps per second, 64 copies on 2 threads, beside EnvPool's -v5 versions of
# the same environments (MuJoCo in C++), in the same minutes: our criterion benchmark of all five,
# then EnvPool's five, alternated ROUNDS times (default 2):
#
#   bash scripts/bench-mujoco-suite.sh [SECONDS] [ROUNDS]
#
# EnvPool (and NumPy) are installed into .pytools-envpool (git-ignored) when missing.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup-mujoco.sh >/dev/null
peer="$PWD/.pytools-envpool"
if ! PYTHONPATH="$peer" python3 -c "import envpool" >/dev/null 2>&1; then
    python3 -m pip install --quiet --disable-pip-version-check --target "$peer" "envpool==1.2.5" "numpy==2.2.1"
fi
seconds="${1:-5}"
rounds="${2:-2}"
for round in $(seq "$rounds"); do
    echo "== round $round: ours (criterion, env_step/<env>/64x2t)"
    cargo bench --features mujoco --bench throughput -- \
        'env_step/(half-cheetah|ant|walker2d|swimmer|humanoid)/' --measurement-time "$seconds" 2>&1 |
        grep -E "^env_step|thrpt" || true
    echo "== round $round: EnvPool"
    for id in HalfCheetah-v5 Ant-v5 Walker2d-v5 Swimmer-v5 Humanoid-v5; do
        PYTHONPATH="$peer" python3 scripts/envpool_bench.py --env-id "$id" --envs 64 --threads 2 --seconds "$seconds"
    done
done
