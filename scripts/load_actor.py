"""The mean action of a trained skill, read from an iterdiayn-gpu checkpoint with safetensors and
NumPy alone (no PyTorch needed; torch.from_numpy turns each array into a tensor).

    python3 scripts/load_actor.py RUN_DIR --skill K --obs 0.1,-0.2,...

prints the skill's mean action tanh(mean) in [-1, 1] as a JSON list. The layout is in the
checkpoint's own metadata (`layout`): each layer computes x @ weight[0] + bias[0, 0], ReLU after
the first two, and the actor's input is the observation followed by the one-hot skill.
"""

import argparse
import json
import pathlib

import numpy as np
from safetensors import safe_open
from safetensors.numpy import load_file


def mlp(tensors, net, x):
    """The network `net` applied to the input row x."""
    layers = sorted({int(name.split(".")[2]) for name in tensors if name.startswith(f"{net}.layers.") and name.endswith(".weight")})
    for layer in layers:
        x = x @ tensors[f"{net}.layers.{layer}.weight"][0] + tensors[f"{net}.layers.{layer}.bias"][0, 0]
        if layer != layers[-1]:
            x = np.maximum(x, 0.0)
    return x


def mean_action(run_dir, skill, obs):
    path = pathlib.Path(run_dir) / "checkpoint.safetensors"
    tensors = load_file(str(path))
    with safe_open(str(path), framework="numpy") as f:
        state = json.loads(f.metadata()["state"])
    agent = state["agent"]
    one_hot = np.zeros(agent["max_skills"], dtype=np.float32)
    one_hot[skill] = 1.0
    head = mlp(tensors, "actor", np.concatenate([np.asarray(obs, dtype=np.float32), one_hot]))
    # The head is the mean, then the log standard deviation, of each action value.
    return np.tanh(head[: agent["act_dim"]])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir")
    parser.add_argument("--skill", type=int, required=True)
    parser.add_argument("--obs", required=True, help="the observation, comma separated")
    args = parser.parse_args()
    obs = [float(v) for v in args.obs.split(",")]
    print(json.dumps([float(a) for a in mean_action(args.run_dir, args.skill, obs)]))


if __name__ == "__main__":
    main()
