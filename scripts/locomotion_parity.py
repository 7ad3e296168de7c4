#!/usr/bin/env python3
"""Records Gymnasium's MuJoCo -v5 locomotion environments (HalfCheetah, Ant, Walker2d, Swimmer,
Humanoid) on fixed action sequences from the zero-noise start, for
envs/tests/locomotion_parity.rs to replay. One JSON file per environment.

    python3 -m venv venv && venv/bin/pip install "gymnasium[mujoco]==1.4.0" "mujoco==3.17.0"
    venv/bin/python scripts/locomotion_parity.py envs/tests/data

Actions are rounded to float32 before Gymnasium sees them: the Rust side steps with f32 actions,
so both sides then apply exactly the same controls.
"""
import json, os, sys
import numpy as np
import gymnasium as gym
import mujoco

ENVS = {
    "half-cheetah": "HalfCheetah-v5",
    "ant": "Ant-v5",
    "walker2d": "Walker2d-v5",
    "swimmer": "Swimmer-v5",
    "humanoid": "Humanoid-v5",
}


def short(x):
    """Ten significant digits: far inside the 1e-5 the replay checks, and half the file."""
    return float(f"{x:.10g}")


def record(env_id, name, actions, **options):
    env = gym.make(env_id, reset_noise_scale=0.0, **options)
    obs, _ = env.reset(seed=0)
    case = {"name": name, "options": options, "start": [short(x) for x in obs], "actions": [], "obs": [],
            "reward": [], "terminated": [], "healthy": [], "x": [], "y": []}
    for a in actions:
        a = np.asarray(a, dtype=np.float32).astype(np.float64)
        obs, reward, terminated, truncated, info = env.step(a)
        case["actions"].append([float(x) for x in a])
        case["obs"].append([short(x) for x in obs])
        case["reward"].append(float(reward))
        case["terminated"].append(bool(terminated))
        # HalfCheetah and Swimmer have no health rule.
        case["healthy"].append(bool(getattr(env.unwrapped, "is_healthy", True)))
        case["x"].append(float(info["x_position"]))
        case["y"].append(float(info.get("y_position", 0.0)))
        if terminated or truncated:
            break
    env.close()
    return case


def cases_for(env_id, steps):
    env = gym.make(env_id)
    low, high = env.action_space.low, env.action_space.high
    dim = env.action_space.shape[0]
    env.close()
    cases = [record(env_id, "zero", np.zeros((steps, dim)))]
    for seed in (0, 1, 2):
        rng = np.random.default_rng(seed)
        cases.append(record(env_id, f"uniform-{seed}", rng.uniform(low, high, size=(steps, dim))))
        cases.append(record(env_id, f"small-{seed}", 0.3 * rng.uniform(low, high, size=(steps, dim))))
    # Beyond the control range: MuJoCo clamps the controls, the cost counts the raw actions.
    over = np.where(np.arange(dim) % 2 == 0, 1.7 * high, 2.0 * low)
    cases.append(record(env_id, "clamped", np.tile(over, (steps // 2, 1))))
    rng = np.random.default_rng(7)
    cases.append(record(env_id, "with-positions", rng.uniform(low, high, size=(steps, dim)),
                        exclude_current_positions_from_observation=False))
    if env_id in ("Ant-v5", "Humanoid-v5"):
        rng = np.random.default_rng(8)
        cases.append(record(env_id, "no-contact-forces", rng.uniform(low, high, size=(steps, dim)),
                            include_cfrc_ext_in_observation=False))
    if env_id in ("Ant-v5", "Walker2d-v5", "Humanoid-v5"):
        # Past the first unhealthy state, which would have ended the episode: each action value
        # at one end of its range, so that the body falls (Ant: leaps or flips) within the
        # sequence, and then goes on.
        rng = np.random.default_rng(9)
        case = record(env_id, "no-termination", np.where(rng.random((steps, dim)) < 0.5, low, high),
                      terminate_when_unhealthy=False)
        assert len(case["reward"]) == steps and not any(case["terminated"]), env_id
        assert not all(case["healthy"]), f"{env_id}: the no-termination sequence stays healthy"
        cases.append(case)
    return cases


def main():
    assert mujoco.__version__ == "3.17.0", f"parity data needs mujoco 3.17.0, not {mujoco.__version__}"
    out = sys.argv[1]
    for short, env_id in ENVS.items():
        cases = cases_for(env_id, 200)
        meta = {"gymnasium": gym.__version__, "mujoco": mujoco.__version__, "env": env_id,
                "reset_noise_scale": 0.0, "actions": "float32"}
        path = os.path.join(out, f"{short}_parity.json")
        with open(path, "w") as f:
            json.dump({"meta": meta, "cases": cases}, f, separators=(",", ":"))
        ends = ", ".join(f"{c['name']} {len(c['reward'])}{'T' if c['terminated'][-1] else ''}" for c in cases)
        print(f"{env_id}: {ends} ({os.path.getsize(path) // 1024} KiB)")


if __name__ == "__main__":
    main()
