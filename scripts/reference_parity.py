"""Golden data for the reference learner: three updates of the published algorithm, in PyTorch.

The published code (the paper's repository, on DIAYN-PyTorch) trains SAC with a state-value
network. This script writes that update from its equations, independently of our code:

  ã ~ π(·|s) reparameterised, u = μ + σ·ε, ã = tanh u,
      log π(ã|s) = Σ_j [log N(u_j; μ_j, σ_j) − log(1 − ã_j² + 1e-6)], log σ clamped to [−20, 2]
  q = min(Q_1(s, ã), Q_2(s, ã))                    (the critics before this update's step)
  V's loss      mean (V(s) − [q − α log π(ã|s)])²  (the target held constant)
  r = log softmax(D(s'))_z − log(p(z) + 1e-6),     p(z) = 1/n, the softmax over every output
  Q_i's loss    mean (Q_i(s, a) − [r + γ(1 − d) V'(s')])²
  π's loss      mean (α log π(ã|s) − q)
  D's loss      cross-entropy of D(s) against z
  each network one Adam step (3e-4, betas 0.9/0.999, eps 1e-8) on its own loss, then
  V' ← τ V + (1 − τ) V'.

Networks take s ‖ one-hot(z) (the critics ‖ a too); the discriminator takes s. The actor has two
output layers (μ and log σ); in our layout they are one layer of 2|A| outputs, μ first.

It draws the initial weights (He-normal hidden layers, Xavier-uniform output layers, zero
biases), three batches and the noise ε with NumPy, runs three updates, and writes everything to
one safetensors file in our checkpoint layout: `initial.<net>.layers.<l>.{weight,bias}`
(weights [copies, in, out]), `batch.<k>.{obs,action,next_obs,skill,done}` ([1, B, ·]),
`batch.<k>.noise` ([2, B, |A|]: our update's noise for s' then for s; this learner reads only the
second), and `after.<k>.<net>…` after update k, computed in float32, and `after64.<k>.<net>…`,
the same updates computed in float64 from the same inputs. Settings are in the metadata.

    python3 scripts/reference_parity.py tests/data/reference_parity.safetensors

needs torch, numpy and safetensors; the test `tests/suite/parity.rs` reads the file without them.
"""

import json
import sys

import numpy as np
import torch
from safetensors.numpy import save_file

SETTINGS = {
    "obs_dim": 6,
    "act_dim": 3,
    "max_skills": 4,
    "active_skills": 3,
    "hidden": 32,
    "batch": 32,
    "updates": 3,
    "lr": 3e-4,
    "gamma": 0.99,
    "tau": 0.005,
    "alpha": 0.1,
    "seed": 20261217,
}


def as_ours(x):
    """A constant as our float32 settings hold it (the float64 run then differs from ours only
    by rounding, not by the constants)."""
    return float(np.float32(x))


# Our settings are float32; α is exp of log α, which our agent computes in float32; the
# pseudo-reward's −log(1/n + 1e-6) reaches our update as a float32 constant.
LR, BETAS, EPS = as_ours(SETTINGS["lr"]), (as_ours(0.9), as_ours(0.999)), as_ours(1e-8)
GAMMA, TAU = as_ours(SETTINGS["gamma"]), as_ours(SETTINGS["tau"])
ALPHA = float(np.exp(np.float64(np.log(np.float32(SETTINGS["alpha"])))))
NEG_LOG_P = as_ours(-np.log(1.0 / SETTINGS["active_skills"] + 1e-6))


def draw_mlp(rng, sizes, copies):
    """Per copy: He-normal hidden weights N(0, 2/in), Xavier-uniform output weights, zero biases.
    Returns [w0, b0, w1, b1, w2, b2] in our layout ([copies, in, out], [copies, 1, out])."""
    params = []
    layers = len(sizes) - 1
    for layer in range(layers):
        fan_in, fan_out = sizes[layer], sizes[layer + 1]
        if layer + 1 < layers:
            w = rng.normal(0.0, np.sqrt(2.0 / fan_in), (copies, fan_in, fan_out))
        else:
            w = xavier(rng, fan_in, fan_out, copies)
        params += [w.astype(np.float32), np.zeros((copies, 1, fan_out), np.float32)]
    return params


def xavier(rng, fan_in, fan_out, copies):
    bound = np.sqrt(6.0 / (fan_in + fan_out))
    return rng.uniform(-bound, bound, (copies, fan_in, fan_out))


def initial_weights(rng, s):
    o, a, k, h = s["obs_dim"], s["act_dim"], s["max_skills"], s["hidden"]
    actor = draw_mlp(rng, [o + k, h, h, 2 * a], 1)
    # The published actor has separate μ and log σ layers, each Xavier over its own |A| outputs.
    actor[4] = np.concatenate([xavier(rng, h, a, 1), xavier(rng, h, a, 1)], axis=2).astype(np.float32)
    value = draw_mlp(rng, [o + k, h, h, 1], 1)
    return {
        "actor": actor,
        "critic": draw_mlp(rng, [o + k + a, h, h, 1], 2),
        "value": value,
        "value_target": [p.copy() for p in value],
        "disc": draw_mlp(rng, [o, h, h, k], 1),
    }


def batches(rng, s):
    o, a, b, n = s["obs_dim"], s["act_dim"], s["batch"], s["active_skills"]
    out = []
    for _ in range(s["updates"]):
        out.append(
            {
                "obs": rng.normal(0.0, 1.0, (1, b, o)),
                "action": np.tanh(rng.normal(0.0, 0.7, (1, b, a))),
                "next_obs": rng.normal(0.0, 1.0, (1, b, o)),
                "skill": rng.integers(0, n, (1, b, 1)).astype(np.float64),
                "done": (rng.uniform(size=(1, b, 1)) < 0.2).astype(np.float64),
                "noise": rng.normal(0.0, 1.0, (2, b, a)),
            }
        )
    return [{name: t.astype(np.float32) for name, t in batch.items()} for batch in out]


class Mlp(torch.nn.Module):
    """Linear, ReLU, Linear, ReLU, Linear, from one copy of our layout's parameters."""

    def __init__(self, params, copy=0):
        super().__init__()
        self.layers = torch.nn.ModuleList()
        for w, bias in zip(params[0::2], params[1::2]):
            layer = torch.nn.Linear(w.shape[1], w.shape[2])
            with torch.no_grad():
                layer.weight.copy_(torch.from_numpy(w[copy].T.copy()))
                layer.bias.copy_(torch.from_numpy(bias[copy, 0].copy()))
            self.layers.append(layer)

    def forward(self, x):
        for layer in self.layers[:-1]:
            x = torch.relu(layer(x))
        return self.layers[-1](x)

    def ours(self):
        """Our layout's parameters, one copy."""
        out = []
        for layer in self.layers:
            out += [layer.weight.detach().numpy().T[None].copy(), layer.bias.detach().numpy()[None, None].copy()]
        return out


class Actor(torch.nn.Module):
    """Two hidden layers, then separate μ and log σ layers, as the published policy has."""

    def __init__(self, params, act_dim):
        super().__init__()
        w2, b2 = params[4], params[5]
        self.body = Mlp(params[:4])
        self.mu = Mlp([w2[:, :, :act_dim], b2[:, :, :act_dim]])
        self.log_std = Mlp([w2[:, :, act_dim:], b2[:, :, act_dim:]])

    def sample(self, x, eps):
        h = torch.relu(self.body(x))
        mu, log_std = self.mu(h), self.log_std(h).clamp(-20.0, 2.0)
        std = log_std.exp()
        u = mu + std * eps
        action = torch.tanh(u)
        gauss = torch.distributions.Normal(mu, std).log_prob(u)
        logp = (gauss - torch.log(1.0 - action**2 + 1e-6)).sum(-1, keepdim=True)
        return action, logp

    def ours(self):
        body, mu, log_std = self.body.ours(), self.mu.ours(), self.log_std.ours()
        return body + [np.concatenate([mu[0], log_std[0]], axis=2), np.concatenate([mu[1], log_std[1]], axis=2)]


def one_hot(z, width):
    return torch.nn.functional.one_hot(z.long().squeeze(-1), width).to(torch.get_default_dtype())


def run(init, data, dtype):
    """The three updates in `dtype` from the (float32) inputs; our layout's weights after each."""
    s = SETTINGS
    torch.set_default_dtype(dtype)
    as_dtype = lambda params: [p.astype(np.float64 if dtype == torch.float64 else np.float32) for p in params]
    k, a = s["max_skills"], s["act_dim"]
    actor = Actor(as_dtype(init["actor"]), a)
    critic = as_dtype(init["critic"])
    q1, q2 = Mlp(critic, 0), Mlp(critic, 1)
    value, value_target = Mlp(as_dtype(init["value"])), Mlp(as_dtype(init["value_target"]))
    disc = Mlp(as_dtype(init["disc"]))
    opts = [torch.optim.Adam(net.parameters(), lr=LR, betas=BETAS, eps=EPS) for net in (actor, value, q1, q2, disc)]
    after = []
    for batch in data:
        t = {name: torch.from_numpy(v[0]).to(dtype) for name, v in batch.items() if name != "noise"}
        eps = torch.from_numpy(batch["noise"][1]).to(dtype)
        z = one_hot(t["skill"], k)
        s_in, s_next_in = torch.cat([t["obs"], z], 1), torch.cat([t["next_obs"], z], 1)

        action, logp = actor.sample(s_in, eps)
        q = torch.min(q1(torch.cat([s_in, action], 1)), q2(torch.cat([s_in, action], 1)))
        value_loss = torch.mean((value(s_in) - (q.detach() - ALPHA * logp.detach())) ** 2)

        log_q = torch.log_softmax(disc(t["next_obs"]), -1).gather(-1, t["skill"].long())
        # − log(p(z) + 1e-6), p(z) = 1/n.
        reward = log_q.detach() + NEG_LOG_P
        with torch.no_grad():
            target = reward + GAMMA * value_target(s_next_in) * (1.0 - t["done"])
        sa = torch.cat([s_in, t["action"]], 1)
        q1_loss = torch.mean((q1(sa) - target) ** 2)
        q2_loss = torch.mean((q2(sa) - target) ** 2)
        policy_loss = torch.mean(ALPHA * logp - q)
        disc_loss = torch.nn.functional.cross_entropy(disc(t["obs"]), t["skill"].long().squeeze(-1))

        # Each loss's gradient reaches only its own network's step (the policy loss's gradient
        # into the critics is cleared before theirs is taken).
        for opt, loss in zip(opts, (policy_loss, value_loss, q1_loss, q2_loss, disc_loss)):
            opt.zero_grad()
            loss.backward()
            opt.step()
        with torch.no_grad():
            for tp, vp in zip(value_target.parameters(), value.parameters()):
                tp.copy_(TAU * vp + (1.0 - TAU) * tp)

        c1, c2 = q1.ours(), q2.ours()
        after.append(
            {
                "actor": actor.ours(),
                "critic": [np.concatenate([x, y], axis=0) for x, y in zip(c1, c2)],
                "value": value.ours(),
                "value_target": value_target.ours(),
                "disc": disc.ours(),
            }
        )
    return after


def named(prefix, nets):
    return {
        f"{prefix}.{name}.layers.{i // 2}.{['weight', 'bias'][i % 2]}": p
        for name, params in nets.items()
        for i, p in enumerate(params)
    }


def main(path):
    s = SETTINGS
    rng = np.random.default_rng(s["seed"])
    torch.manual_seed(s["seed"])
    init = initial_weights(rng, s)
    data = batches(rng, s)
    out = {name: np.ascontiguousarray(v, np.float32) for name, v in named("initial", init).items()}
    for step, batch in enumerate(data):
        out.update({f"batch.{step}.{name}": t for name, t in batch.items()})
    # In float32, as both implementations train; and in float64, where rounding is too small
    # to hide a difference in what they compute.
    for prefix, dtype, np_type in [("after", torch.float32, np.float32), ("after64", torch.float64, np.float64)]:
        for step, nets in enumerate(run(init, data, dtype)):
            out.update({n: np.ascontiguousarray(v, np_type) for n, v in named(f"{prefix}.{step}", nets).items()})
    meta = {"settings": json.dumps(s), "torch": torch.__version__}
    save_file(out, path, metadata=meta)
    print(f"{path}: {len(out)} tensors, {s['updates']} updates, torch {torch.__version__}")


if __name__ == "__main__":
    main(sys.argv[1])
