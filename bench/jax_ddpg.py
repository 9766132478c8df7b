"""JAX (CPU) DDPG update-throughput benchmark; same workload as encircle's Rust DDPG bench.

N independent learners. One env step = one full DDPG update per learner:
sample a minibatch from its replay buffer, critic TD update (target actor + critic),
actor update through the critic, soft update of both targets. The whole env step
(all learners, via vmap) is one jax.jit-compiled function.
"""
import argparse
import os
import time

p = argparse.ArgumentParser()
p.add_argument("--robots", type=int, default=4)
p.add_argument("--batch", type=int, default=64)
p.add_argument("--threads", type=int, default=1)
p.add_argument("--seconds", type=float, default=10.0)
p.add_argument("--obs-dim", type=int, default=40)
p.add_argument("--act-dim", type=int, default=2)
args = p.parse_args()

# Thread settings must be in place before jax is imported.
os.sched_setaffinity(0, range(min(args.threads, os.cpu_count())))
os.environ["JAX_PLATFORMS"] = "cpu"
if args.threads == 1:
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") +
                               " --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

BUF, HID, LR, GAMMA, TAU = 100_000, 64, 1e-3, 0.9, 0.01
B1, B2, EPS = 0.9, 0.999, 1e-8  # Adam defaults, as torch.optim.Adam
OBS, ACT, B, N = args.obs_dim, args.act_dim, args.batch, args.robots


def init_mlp(key, sizes):  # torch.nn.Linear default init: U(-1/sqrt(fan_in), 1/sqrt(fan_in))
    params = []
    for k, (i, o) in zip(jax.random.split(key, len(sizes) - 1), zip(sizes[:-1], sizes[1:])):
        kw, kb = jax.random.split(k)
        s = 1.0 / jnp.sqrt(i)
        params.append((jax.random.uniform(kw, (i, o), minval=-s, maxval=s),
                       jax.random.uniform(kb, (o,), minval=-s, maxval=s)))
    return params


def mlp(params, x):
    for w, b in params[:-1]:
        x = jax.nn.relu(x @ w + b)
    w, b = params[-1]
    return x @ w + b


actor = lambda p, o: jnp.tanh(mlp(p, o))  # noqa: E731
critic = lambda p, o, a: mlp(p, jnp.concatenate([o, a], -1))[:, 0]  # noqa: E731


def adam(params, grads, opt):  # same update rule as torch.optim.Adam
    m, v, t = opt
    t = t + 1
    m = jax.tree.map(lambda m, g: B1 * m + (1 - B1) * g, m, grads)
    v = jax.tree.map(lambda v, g: B2 * v + (1 - B2) * g * g, v, grads)
    step = lambda p, m, v: p - LR * (m / (1 - B1 ** t)) / (jnp.sqrt(v / (1 - B2 ** t)) + EPS)  # noqa: E731
    return jax.tree.map(step, params, m, v), (m, v, t)


def init_learner(key):
    ka, kc = jax.random.split(key)
    a, c = init_mlp(ka, [OBS, HID, HID, HID, ACT]), init_mlp(kc, [OBS + ACT, HID, HID, HID, 1])
    zeros = lambda p: (jax.tree.map(jnp.zeros_like, p), jax.tree.map(jnp.zeros_like, p), jnp.zeros(()))  # noqa: E731
    return dict(actor=a, critic=c, actor_t=a, critic_t=c, a_opt=zeros(a), c_opt=zeros(c))


def update(s, buf, key):
    """One full DDPG update of one learner."""
    i = jax.random.randint(key, (B,), 0, BUF)
    o, a, r, o2, d = (x[i] for x in buf)
    y = r + GAMMA * (1 - d) * critic(s["critic_t"], o2, actor(s["actor_t"], o2))
    c_grads = jax.grad(lambda c: jnp.mean((critic(c, o, a) - y) ** 2))(s["critic"])
    c, c_opt = adam(s["critic"], c_grads, s["c_opt"])
    a_grads = jax.grad(lambda p: -jnp.mean(critic(c, o, actor(p, o))))(s["actor"])
    act, a_opt = adam(s["actor"], a_grads, s["a_opt"])
    soft = lambda t, p: jax.tree.map(lambda t, p: t + TAU * (p - t), t, p)  # noqa: E731
    return dict(actor=act, critic=c, actor_t=soft(s["actor_t"], act), critic_t=soft(s["critic_t"], c),
                a_opt=a_opt, c_opt=c_opt)


@jax.jit
def env_step(state, buf, key):
    key, sub = jax.random.split(key)
    return jax.vmap(update)(state, buf, jax.random.split(sub, N)), key


k_init, k_buf, key = jax.random.split(jax.random.PRNGKey(0), 3)
state = jax.vmap(init_learner)(jax.random.split(k_init, N))
kb = jax.random.split(k_buf, 5)
buf = (jax.random.normal(kb[0], (N, BUF, OBS)),                         # obs
       jax.random.uniform(kb[1], (N, BUF, ACT), minval=-1, maxval=1),  # action
       jax.random.normal(kb[2], (N, BUF)),                              # reward
       jax.random.normal(kb[3], (N, BUF, OBS)),                         # next_obs
       (jax.random.uniform(kb[4], (N, BUF)) < 0.01).astype(jnp.float32))  # done

for _ in range(50):  # warm-up incl. compilation (excluded)
    state, key = env_step(state, buf, key)
jax.block_until_ready(state)
steps, t0 = 0, time.perf_counter()
while time.perf_counter() - t0 < args.seconds:
    state, key = env_step(state, buf, key)
    steps += 1
jax.block_until_ready(state)
dt = time.perf_counter() - t0
print(f"jax robots={N} batch={B} threads={args.threads} "
      f"env_steps_per_s={steps / dt:.1f} updates_per_s_per_learner={steps / dt:.1f}")
