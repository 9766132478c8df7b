"""PyTorch (CPU) DDPG update-throughput benchmark; same workload as encircle's Rust DDPG bench.

N independent learners. One env step = one full DDPG update per learner:
sample a minibatch from its replay buffer, critic TD update (target actor + critic),
actor update through the critic, soft update of both targets.
"""
import argparse
import os
import time

import torch
import torch.nn as nn

p = argparse.ArgumentParser()
p.add_argument("--robots", type=int, default=4)
p.add_argument("--batch", type=int, default=64)
p.add_argument("--threads", type=int, default=1)
p.add_argument("--seconds", type=float, default=10.0)
p.add_argument("--obs-dim", type=int, default=40)
p.add_argument("--act-dim", type=int, default=2)
args = p.parse_args()

os.sched_setaffinity(0, range(min(args.threads, os.cpu_count())))
torch.set_num_threads(args.threads)
torch.set_num_interop_threads(1)
torch.manual_seed(0)

BUF, HID, LR, GAMMA, TAU = 100_000, 64, 1e-3, 0.9, 0.01
OBS, ACT, B = args.obs_dim, args.act_dim, args.batch


def mlp(i, o, out_act=None):
    layers = [nn.Linear(i, HID), nn.ReLU(), nn.Linear(HID, HID), nn.ReLU(),
              nn.Linear(HID, HID), nn.ReLU(), nn.Linear(HID, o)]
    return nn.Sequential(*layers, *([out_act] if out_act else []))


class Learner:
    def __init__(self):
        self.actor, self.critic = mlp(OBS, ACT, nn.Tanh()), mlp(OBS + ACT, 1)
        self.actor_t, self.critic_t = mlp(OBS, ACT, nn.Tanh()), mlp(OBS + ACT, 1)
        self.actor_t.load_state_dict(self.actor.state_dict())
        self.critic_t.load_state_dict(self.critic.state_dict())
        self.a_opt = torch.optim.Adam(self.actor.parameters(), lr=LR)
        self.c_opt = torch.optim.Adam(self.critic.parameters(), lr=LR)
        # replay buffer of random float32 transitions
        self.obs, self.next_obs = torch.randn(BUF, OBS), torch.randn(BUF, OBS)
        self.act = torch.rand(BUF, ACT) * 2 - 1
        self.rew = torch.randn(BUF, 1)
        self.done = (torch.rand(BUF, 1) < 0.01).float()

    def update(self):
        i = torch.randint(0, BUF, (B,))
        o, a, r, o2, d = self.obs[i], self.act[i], self.rew[i], self.next_obs[i], self.done[i]
        with torch.no_grad():
            y = r + GAMMA * (1 - d) * self.critic_t(torch.cat([o2, self.actor_t(o2)], 1))
        c_loss = ((self.critic(torch.cat([o, a], 1)) - y) ** 2).mean()
        self.c_opt.zero_grad()
        c_loss.backward()
        self.c_opt.step()
        a_loss = -self.critic(torch.cat([o, self.actor(o)], 1)).mean()
        self.a_opt.zero_grad()
        a_loss.backward()
        self.a_opt.step()
        with torch.no_grad():
            for net, tgt in ((self.actor, self.actor_t), (self.critic, self.critic_t)):
                torch._foreach_lerp_(list(tgt.parameters()), list(net.parameters()), TAU)


learners = [Learner() for _ in range(args.robots)]


def env_step():
    for l in learners:
        l.update()


for _ in range(50):  # warm-up (excluded)
    env_step()
steps, t0 = 0, time.perf_counter()
while time.perf_counter() - t0 < args.seconds:
    env_step()
    steps += 1
dt = time.perf_counter() - t0
print(f"torch robots={args.robots} batch={B} threads={args.threads} "
      f"env_steps_per_s={steps / dt:.1f} updates_per_s_per_learner={steps / dt:.1f}")
