#!/usr/bin/env bash
# BipedalWalker's steps per second on each engine, 64 copies on 2 threads, beside EnvPool's
# BipedalWalker-v3 (Box2D in C++), in the same minutes: the criterion benchmark of both of our
# engines, then EnvPool, twice over. EnvPool (and NumPy) are installed into .pytools-envpool
# (git-ignored) when missing.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup-box2d.sh >/dev/null
peer="$PWD/.pytools-envpool"
if ! PYTHONPATH="$peer" python3 -c "import envpool" >/dev/null 2>&1; then
    python3 -m pip install --quiet --disable-pip-version-check --target "$peer" "envpool==1.2.5" "numpy==2.2.1"
fi
for round in 1 2; do
    echo "== round $round: ours (criterion, env_step/bipedal-walker_*)"
    cargo bench --features box2d --bench throughput -- 'env_step/bipedal-walker_' 2>&1 |
        grep -E "^env_step|thrpt" || true
    echo "== round $round: EnvPool"
    PYTHONPATH="$peer" python3 scripts/envpool_bench.py --env-id BipedalWalker-v3 --envs 64 --threads 2 --seconds 10
done
