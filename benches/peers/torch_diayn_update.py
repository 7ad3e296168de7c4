#!/usr/bin/env python3
"""The PyTorch peer of `cargo bench -- update/cpu_paper_sizes`: one SAC + DIAYN gradient update,
eager PyTorch, the same networks, losses and optimiser steps as the trainer's update.

Per update: a replay batch (random numbers here: the cost does not depend on them), the DIAYN
pseudo-reward log q(z|s') - log p(z) from the discriminator, the soft Bellman target from the
target critics at a fresh action for s', one Adam step of the twin critics, one of the actor on
alpha log pi - min Q, one of the discriminator's cross-entropy, and Polyak averaging of the
target critics. Prints `torch: N updates/s`.

    pip install torch
    python3 benches/peers/torch_diayn_update.py --threads 2 --seconds 8
"""
import argparse
import math
import time

import torch
from torch import nn


def network(inputs: int, hidden: int, outputs: int) -> nn.Module:
    return nn.Sequential(
        nn.Linear(inputs, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, outputs)
    )


def squashed_sample(head: torch.Tensor):
    """tanh-Gaussian action and its log-probability (log sigma clamped to [-20, 2])."""
    mean, log_std = head.chunk(2, dim=-1)
    log_std = log_std.clamp(-20.0, 2.0)
    noise = torch.randn_like(mean)
    action = torch.tanh(mean + log_std.exp() * noise)
    log_prob = (-0.5 * noise.pow(2) - log_std - 0.5 * math.log(2.0 * math.pi)).sum(-1, keepdim=True)
    log_prob = log_prob - torch.log(1.0 - action.pow(2) + 1e-6).sum(-1, keepdim=True)
    return action, log_prob


class Update:
    def __init__(self, obs: int, act: int, skills: int, hidden: int, lr: float):
        self.skills = skills
        self.actor = network(obs + skills, hidden, 2 * act)
        # The twin critics and their targets.
        self.critics = nn.ModuleList([network(obs + skills + act, hidden, 1) for _ in range(2)])
        self.targets = nn.ModuleList([network(obs + skills + act, hidden, 1) for _ in range(2)])
        self.targets.load_state_dict(self.critics.state_dict())
        self.discriminator = network(obs, hidden, skills)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=lr)
        self.critic_opt = torch.optim.Adam(self.critics.parameters(), lr=lr)
        self.disc_opt = torch.optim.Adam(self.discriminator.parameters(), lr=lr)

    def __call__(self, s, a, s_next, z, done, alpha=0.1, gamma=0.99, tau=0.005):
        one_hot = nn.functional.one_hot(z, self.skills).float()
        with torch.no_grad():
            log_q = torch.log_softmax(self.discriminator(s_next), -1).gather(1, z[:, None])
            reward = log_q + math.log(self.skills)
            a_next, logp_next = squashed_sample(self.actor(torch.cat([s_next, one_hot], -1)))
            x_next = torch.cat([s_next, one_hot, a_next], -1)
            q_next = torch.min(self.targets[0](x_next), self.targets[1](x_next))
            target = reward + gamma * (1.0 - done) * (q_next - alpha * logp_next)
        x = torch.cat([s, one_hot, a], -1)
        critic_loss = sum((q(x) - target).pow(2).mean() for q in self.critics)
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self.critic_opt.step()

        a_new, logp = squashed_sample(self.actor(torch.cat([s, one_hot], -1)))
        x_new = torch.cat([s, one_hot, a_new], -1)
        actor_loss = (alpha * logp - torch.min(self.critics[0](x_new), self.critics[1](x_new))).mean()
        self.actor_opt.zero_grad()
        actor_loss.backward()
        self.actor_opt.step()

        disc_loss = nn.functional.cross_entropy(self.discriminator(s_next), z)
        self.disc_opt.zero_grad()
        disc_loss.backward()
        self.disc_opt.step()

        with torch.no_grad():
            for t, c in zip(self.targets.parameters(), self.critics.parameters()):
                t.mul_(1.0 - tau).add_(c, alpha=tau)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--obs", type=int, default=11)
    p.add_argument("--act", type=int, default=3)
    p.add_argument("--skills", type=int, default=15)
    p.add_argument("--hidden", type=int, default=300)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seconds", type=float, default=8.0)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    update = Update(args.obs, args.act, args.skills, args.hidden, 3e-4)
    b = args.batch

    def batch():
        return (
            torch.randn(b, args.obs),
            torch.rand(b, args.act) * 2 - 1,
            torch.randn(b, args.obs),
            torch.randint(0, args.skills, (b,)),
            torch.zeros(b, 1),
        )

    for _ in range(20):  # warm-up
        update(*batch())
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < args.seconds:
        update(*batch())
        count += 1
    print(f"torch: {count / (time.perf_counter() - start):.1f} updates/s")


if __name__ == "__main__":
    main()
