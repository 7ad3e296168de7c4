"""Golden data for the Box2D walker: Gymnasium's own BipedalWalker-v3 (and its hardcore course) on
PyPI's Box2D, stepped through recorded action sequences, and its heuristic controller over seeds
0 to 19.

    python3 -m pip install --target /tmp/gymenv gymnasium==1.0.0 box2d==2.3.10 numpy==2.2.1
    PYTHONPATH=/tmp/gymenv python3 scripts/bipedal_parity.py envs/tests/data/bipedal_parity.json

For each sequence: the environment, the seed given to `reset(seed=S)` on a new environment, the
float32 actions stepped, and what Gymnasium returned: the first observation, then after each step
the observation, reward and termination, and the hull's x. A sequence stops at termination.
Float32 values are written in their shortest exact decimal form.

Gymnasium's walker module is loaded from its file, so pygame (which only its package's other
environments and its renderer import) is not needed.
"""

import importlib.util
import json
import pathlib
import sys

import gymnasium
import numpy as np

spec = importlib.util.find_spec("gymnasium")
path = pathlib.Path(spec.origin).parent / "envs" / "box2d" / "bipedal_walker.py"
module_spec = importlib.util.spec_from_file_location("gymnasium_bipedal_walker", path)
walker = importlib.util.module_from_spec(module_spec)
module_spec.loader.exec_module(walker)

STEPS = 300


def f32(values):
    """Float32 values as JSON numbers in their shortest exact form."""
    return [float(np.format_float_positional(np.float32(v), unique=True, trim="-")) for v in values]


def actions_of(kind, seed):
    """A float32 action function of (step, observation) for one sequence."""
    if kind == "heuristic":
        h = walker.BipedalWalkerHeuristics()
        return lambda t, s: h.step_heuristic(s)
    if kind == "random":
        # Piecewise-constant random actions: held for 8 steps, so the legs swing far enough to
        # reach their joint limits and throw the walker about.
        rng = np.random.default_rng(1000 + seed)
        held = {}

        def act(t, s):
            if t // 8 not in held:
                held[t // 8] = rng.uniform(-1.0, 1.0, size=4)
            return held[t // 8]

        return act
    if kind == "sit":
        # Hips forward and knees folded: the walker sits back onto its hull and falls.
        return lambda t, s: np.array([1.0, -1.0, 1.0, -1.0])
    raise ValueError(kind)


def record(hardcore, seed, kind):
    env = walker.BipedalWalker(hardcore=hardcore)
    obs, _ = env.reset(seed=seed)
    act = actions_of(kind, seed)
    seq = {
        "env": "bipedal-walker-hardcore" if hardcore else "bipedal-walker",
        "seed": seed,
        "policy": kind,
        "first_obs": f32(obs),
        "actions": [],
        "obs": [],
        "reward": [],
        "terminated": [],
        "x": [],
    }
    for t in range(STEPS):
        a = np.asarray(act(t, obs), dtype=np.float32)
        obs, reward, terminated, truncated, _ = env.step(a)
        seq["actions"].append(f32(a))
        seq["obs"].append(f32(obs))
        seq["reward"].append(float(reward))
        seq["terminated"].append(bool(terminated))
        seq["x"].append(float(env.hull.position[0]))
        if terminated:
            break
    env.close()
    return seq


def heuristic_episode(seed):
    env = walker.BipedalWalker()
    limit = 1600
    s, _ = env.reset(seed=seed)
    h = walker.BipedalWalkerHeuristics()
    total, steps, terminated = 0.0, 0, False
    while steps < limit:
        s, r, terminated, _, _ = env.step(np.asarray(h.step_heuristic(s), dtype=np.float32))
        total += float(r)
        steps += 1
        if terminated:
            break
    x = float(env.hull.position[0])
    env.close()
    return {"seed": seed, "return": total, "length": steps, "terminated": terminated, "x": x}


def main():
    out = pathlib.Path(sys.argv[1])
    import Box2D

    sequences = [
        record(False, 0, "heuristic"),
        record(False, 6, "heuristic"),
        record(False, 9, "heuristic"),
        record(False, 7, "random"),
        record(False, 2, "sit"),
        record(True, 3, "heuristic"),
    ]
    for s in sequences:
        fall = s["terminated"][-1] and s["reward"][-1] == -100
        print(f"{s['env']} seed {s['seed']} {s['policy']}: {len(s['actions'])} steps, fall {fall}")
    heuristic = [heuristic_episode(seed) for seed in range(20)]
    for e in heuristic:
        print(f"heuristic seed {e['seed']}: return {e['return']:.2f} x {e['x']:.2f} length {e['length']}")
    data = {
        "gymnasium": gymnasium.__version__,
        "box2d": Box2D.__version__,
        "numpy": np.__version__,
        "sequences": sequences,
        "heuristic": heuristic,
    }
    out.write_text(json.dumps(data, separators=(",", ":")) + "\n")


if __name__ == "__main__":
    main()
