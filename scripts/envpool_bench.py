"""Steps per second of one of EnvPool's environments (BipedalWalker-v3, Box2D in C++; the MuJoCo
-v5 suite), the peer of our stepping benchmark (`cargo bench --bench throughput -- env_step`):
the same copies and threads, uniform random actions in [-1, 1] (MuJoCo clamps them to a model's
control range on both sides), resets included (EnvPool resets a finished copy by itself),
synchronous steps of all copies.

    python3 -m pip install --target /tmp/envpoolenv envpool==1.2.5 numpy==2.2.1
    PYTHONPATH=/tmp/envpoolenv python3 scripts/envpool_bench.py --env-id HalfCheetah-v5 --envs 64 --threads 2 --seconds 10

Prints one JSON object: the environment, copies, threads, steps timed and environment steps per
second.
"""

import argparse
import json
import time

import envpool
import numpy as np


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--env-id", default="BipedalWalker-v3")
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seconds", type=float, default=10.0)
    args = p.parse_args()
    env = envpool.make(args.env_id, env_type="gymnasium", num_envs=args.envs, num_threads=args.threads, seed=0)
    dim = env.action_space.shape[0]
    env.reset()
    rng = np.random.default_rng(0)
    # Warm up, then time whole batched steps until the time is spent.
    for _ in range(50):
        env.step(rng.uniform(-1, 1, size=(args.envs, dim)).astype(np.float32))
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < args.seconds:
        env.step(rng.uniform(-1, 1, size=(args.envs, dim)).astype(np.float32))
        steps += 1
    elapsed = time.perf_counter() - start
    print(json.dumps({
        "peer": f"envpool {envpool.__version__} {args.env_id}",
        "envs": args.envs,
        "threads": args.threads,
        "batched_steps": steps,
        "env_steps_per_sec": steps * args.envs / elapsed,
    }))


if __name__ == "__main__":
    main()
