#!/usr/bin/env python3
"""Records Gymnasium's Hopper-v4 (MuJoCo 3.17.0 from PyPI) on fixed action sequences from the
zero-noise start, for envs/tests/hopper_parity.rs to replay.

    pip install "gymnasium[mujoco]" "mujoco==3.17.0"
    python3 scripts/hopper_parity.py envs/tests/data/hopper_parity.json
"""
import json, sys
import numpy as np
import gymnasium as gym
import mujoco


def record(name, actions):
    env = gym.make("Hopper-v4", reset_noise_scale=0.0)
    obs, _ = env.reset(seed=0)
    case = {"name": name, "start": obs.tolist(), "actions": [], "obs": [], "reward": [], "terminated": []}
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(a)
        case["actions"].append([float(x) for x in a])
        case["obs"].append(obs.tolist())
        case["reward"].append(float(reward))
        case["terminated"].append(bool(terminated))
        if terminated or truncated:
            break
    return case


def main():
    assert mujoco.__version__ == "3.17.0", f"parity data needs mujoco 3.17.0, not {mujoco.__version__}"
    cases = [record("zero", np.zeros((400, 3)))]
    for seed in (0, 1, 2):
        rng = np.random.default_rng(seed)
        cases.append(record(f"uniform-{seed}", rng.uniform(-1, 1, size=(400, 3))))
        cases.append(record(f"small-{seed}", 0.3 * rng.uniform(-1, 1, size=(400, 3))))
    # Beyond the control range: MuJoCo clamps the controls, the cost counts the raw actions.
    cases.append(record("clamped", np.tile([[1.7, -2.0, 0.5]], (200, 1))))
    meta = {"gymnasium": gym.__version__, "mujoco": mujoco.__version__, "env": "Hopper-v4", "reset_noise_scale": 0.0}
    with open(sys.argv[1], "w") as f:
        json.dump({"meta": meta, "cases": cases}, f)
    for c in cases:
        print(f"{c['name']}: {len(c['reward'])} steps, terminated={c['terminated'][-1]}")


if __name__ == "__main__":
    main()
