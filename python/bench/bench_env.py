"""Env-steps per second of the Python API, side by side in one run.

    python python/bench/bench_env.py [--seconds S] [--spec reproductions/sim1_priority.ron]

Rows (uniform random actions in [-1, 1] drawn before timing, unless a row
says `sample()`; an episode that ends is reset, inside the timing):
  - encircle ParallelEnv (dict in, dicts out), and with action_space.sample();
  - encircle RawEnv (numpy arrays, no dicts): what the ParallelEnv adds to;
    its step_into (caller's arrays) and step_bound (arrays bound once, no
    argument per step), timed in a bare loop;
  - encircle vector_env at 1, 64 and 1,024 environments, 1 and 2 threads;
  - Env stepped from Rust alone (experiment::throughput: random actions,
    observations written), the cost Python's overhead is measured against;
  - mpe2 simple_spread_v4 (3 agents, continuous) as a ParallelEnv, and VMAS
    simple_spread on CPU at 1, 64 and 1,024 environments with torch on 1
    and 2 threads, if installed (pip install mpe2 / vmas);
  - TorchRL (if installed): encircle.torchrl's environment over the vector
    env, and TorchRL's PettingZooWrapper over the ParallelEnv, each in
    `rollout()` with a fixed action.
Every peer plays episodes of the spec's length (60 steps in Sim I), reset
inside the timing: mpe2 with max_cycles of that length, VMAS with
max_steps of it, every environment reset when it reports done (they end
together), encircle's sub-environments on their own (same-step auto-reset).
Each vector row runs on 1 and on 2 threads; the best of the two is the one
compared, and both are shown. Each row is timed for about S seconds after a
short warm-up; the table gives env-steps/s (one step of one environment,
all agents), microseconds per env-step and the ratio to the rows named in
the notes, and the first line the load average before and after.

On a machine shared with other sessions, Linux splits the CPU between
sessions (autogroups) before `nice` counts, so 2 threads get about one
core's worth beside another session's work; `echo -20 >
/proc/self/autogroup` (root) before the run gives this session nearly both.
"""

from __future__ import annotations

import os

# numpy's BLAS threads spin beside the timed loops otherwise; one is enough.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import pathlib
import time

import numpy as np

import encircle
from encircle import _encircle

ROOT = pathlib.Path(__file__).resolve().parents[2]


def timed(step, seconds, batch=1):
    """Calls `step()` until `seconds` pass; returns env-steps/s (`batch`
    env-steps per call)."""
    for _ in range(20):
        step()
    n, start = 0, time.perf_counter()
    while True:
        for _ in range(50):
            step()
        n += 50
        el = time.perf_counter() - start
        if el >= seconds:
            return n * batch / el


def parallel_row(spec, seconds, sample):
    env = encircle.parallel_env(spec, seed=1)
    env.reset()
    rng = np.random.default_rng(0)
    pool = [{a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.possible_agents} for _ in range(1000)]
    k = [0]

    def step():
        if not env.agents:
            env.reset()
        if sample:
            env.step({a: env.action_space(a).sample() for a in env.agents})
        else:
            env.step(pool[k[0] % 1000])
            k[0] += 1

    return timed(step, seconds)


def raw_setup(spec):
    raw = _encircle.RawEnv(str(spec), [], None, 1)
    raw.reset()
    pool = np.random.default_rng(0).uniform(-1, 1, (1000, len(raw.obs_dims), 2)).astype(np.float32)
    return raw, pool


def raw_row(spec, seconds):
    raw, pool = raw_setup(spec)
    k = [0]

    def step():
        if raw.ended:
            raw.reset()
        raw.step(pool[k[0] % 1000])
        raw.observe()
        k[0] += 1

    return timed(step, seconds)


def bare_loop(raw, step, seconds):
    """Env-steps/s of `step()` in a bare loop (no closure call, no action
    indexing per step: what the loop itself costs stays out of the row),
    resetting an episode that ends."""
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(1000):
            term, trunc = step()
            if term or trunc:
                raw.reset()
        n += 1000
    return n / (time.perf_counter() - start)


def raw_into_row(spec, seconds):
    raw, pool = raw_setup(spec)
    obs = np.zeros((raw.robots, raw.obs_dims[0]), np.float32)
    rew = np.zeros(len(raw.obs_dims))
    target = np.zeros(raw.obs_dims[-1], np.float32) if raw.learned_target else None
    actions = iter(())

    def step():
        nonlocal actions
        a = next(actions, None)
        if a is None:
            actions = iter(pool)
            a = next(actions)
        return raw.step_into(a, obs, rew, target)

    return bare_loop(raw, step, seconds)


def raw_bound_row(spec, seconds):
    raw, pool = raw_setup(spec)
    obs = np.zeros((raw.robots, raw.obs_dims[0]), np.float32)
    rew = np.zeros(len(raw.obs_dims))
    target = np.zeros(raw.obs_dims[-1], np.float32) if raw.learned_target else None
    actions = pool[0].copy()
    raw.bind(actions, obs, rew, target)
    # One fixed random action per agent: a policy would write into
    # `actions` in place, which is its own cost, not the environment's.
    return bare_loop(raw, raw.step_bound, seconds)


def vector_row(spec, seconds, e, threads):
    vec = encircle.vector_env(spec, e, seed=1, threads=threads)
    vec.reset()
    rng = np.random.default_rng(0)
    pool = [rng.uniform(-1, 1, (e, len(vec.agents), 2)).astype(np.float32) for _ in range(8)]
    k = [0]

    def step():
        vec.step(pool[k[0] % 8])
        k[0] += 1

    return timed(step, seconds, batch=e)


def rust_row(spec, seconds):
    return _encircle.rust_env_steps_per_sec(str(spec), seconds)


def mpe2_row(seconds, steps):
    try:
        from mpe2 import simple_spread_v4 as simple_spread
    except ImportError:
        return None
    env = simple_spread.parallel_env(N=3, continuous_actions=True, max_cycles=steps)
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    space = env.action_space(env.possible_agents[0])
    pool = [{a: rng.uniform(space.low, space.high).astype(np.float32) for a in env.possible_agents} for _ in range(1000)]
    k = [0]

    def step():
        if not env.agents:
            env.reset()
        env.step(pool[k[0] % 1000])
        k[0] += 1

    return timed(step, seconds)


def vmas_row(seconds, e, threads, steps):
    try:
        import torch
        import vmas
    except ImportError:
        return None
    torch.set_num_threads(threads)
    env = vmas.make_env("simple_spread", num_envs=e, device="cpu", continuous_actions=True, n_agents=3, seed=1, max_steps=steps)
    env.reset()
    acts = [torch.rand(e, 2) * 2 - 1 for _ in env.agents]

    def step():
        _, _, dones, _ = env.step(acts)
        if dones.all():
            env.reset()
        elif dones.any():
            for i in torch.nonzero(dones).flatten().tolist():
                env.reset_at(i)

    return timed(step, seconds, batch=e)


def torchrl_rows(spec, seconds, threads):
    """Env-steps/s of TorchRL's rollout() over encircle.torchrl's
    environment at 1, 64 and 1,024 environments (`threads` threads at
    1,024), and over PettingZooWrapper(parallel_env); None without
    torchrl."""
    try:
        import torch
        from torchrl.envs import PettingZooWrapper

        from encircle.torchrl import TorchRLVectorEnv
    except ImportError:
        return None
    torch.set_num_threads(1)

    def rate(env, e):
        g = torch.Generator().manual_seed(0)
        acts = {k: torch.rand(spec_.shape, generator=g) * 2 - 1 for k, spec_ in env.full_action_spec.items(True, True)}

        def policy(td):
            for k, a in acts.items():
                td.set(k, a)
            return td

        env.rollout(20, policy, break_when_any_done=False)
        n, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            env.rollout(100, policy, break_when_any_done=False)
            n += 100
        return n * e / (time.perf_counter() - start)

    rows = {"pz": rate(PettingZooWrapper(encircle.parallel_env(spec, seed=1), use_mask=False), 1)}
    for e in (1, 64, 1024):
        rows[e] = rate(TorchRLVectorEnv(spec, e, seed=1, threads=threads if e >= 1024 else 1), e)
    return rows


def best_of(rows, e):
    """The better of 1 and 2 threads at `e` environments, and a note with both."""
    one, two = rows[(e, 1)], rows[(e, 2)]
    return max(one, two), f"1 thread {one:,.0f}, 2 threads {two:,.0f}"


def vector_rows(spec, s, rust1):
    """The vector_env rows at 1, 64 and 1,024 environments and VMAS's,
    each the best of 1 and 2 threads, and the rates by (envs, threads)."""
    rows = []
    steps = _encircle.RawEnv(str(spec), [], None, 1).max_steps
    vec, vm = {}, {}
    # Side by side: each encircle row beside VMAS's at the same size and
    # thread count, so that a change in the machine's load hits both.
    for e in (1, 64, 1024):
        for t in (1, 2):
            vec[(e, t)] = vector_row(spec, s, e, t)
            v = vmas_row(s, e, t, steps)
            if v is not None:
                vm[(e, t)] = v
    for e in (1, 64, 1024):
        best, both = best_of(vec, e)
        note = f"best of {both}; {rust1 / best:.2f}x Rust per env-step"
        if vm:
            note += f"; {best / best_of(vm, e)[0]:.1f}x VMAS's best"
        if e == 1024:
            note += f"; 2 threads {vec[(e, 2)] / vec[(e, 1)]:.2f}x 1 thread"
        rows.append((f"encircle vector_env, {e} envs", best, note))
    for e in (1, 64, 1024):
        if vm:
            best, both = best_of(vm, e)
            rows.append((f"VMAS simple_spread CPU, {e} envs ({steps}-step episodes)", best, f"best of {both}"))
    return rows, vec


def report(spec, s, load, rows):
    print(f"spec {pathlib.Path(spec).name}, {s:.1f} s per row; load average (1 min) {load:.2f} before, {os.getloadavg()[0]:.2f} after, {os.cpu_count()} CPUs\n")
    print("| row | env-steps/s | µs per env-step | notes |")
    print("|---|---:|---:|---|")
    for name, rate, note in rows:
        print(f"| {name} | {rate:,.0f} | {1e6 / rate:.2f} | {note} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--spec", default=str(ROOT / "reproductions" / "sim1_priority.ron"))
    ap.add_argument("--vector-only", action="store_true", help="only the vector rows: encircle vector_env and VMAS (and Rust alone)")
    args = ap.parse_args()
    s, spec = args.seconds, args.spec
    load = os.getloadavg()[0]
    rows = []
    rust1 = rust_row(spec, s)
    rows.append(("Env from Rust alone (encircle bench's env-alone column)", rust1, "1.00x Rust"))
    if args.vector_only:
        return report(spec, s, load, rows + vector_rows(spec, s, rust1)[0])
    raw = raw_row(spec, s)
    rows.append(("encircle RawEnv (numpy)", raw, f"Python overhead {rust1 / raw:.2f}x Rust"))
    raw_into = raw_into_row(spec, s)
    rows.append(("encircle RawEnv.step_into (preallocated arrays)", raw_into, f"Python overhead {rust1 / raw_into:.2f}x Rust"))
    raw_bound = raw_bound_row(spec, s)
    rows.append(("encircle RawEnv.step_bound (arrays bound once)", raw_bound, f"Python overhead {rust1 / raw_bound:.2f}x Rust"))
    par = parallel_row(spec, s, sample=False)
    rows.append(("encircle ParallelEnv", par, f"{rust1 / par:.2f}x Rust"))
    par_sample = parallel_row(spec, s, sample=True)
    rows.append(("encircle ParallelEnv, sample()", par_sample, ""))
    vrows, vec = vector_rows(spec, s, rust1)
    rows += vrows
    steps = _encircle.RawEnv(str(spec), [], None, 1).max_steps
    mpe = mpe2_row(s, steps)
    if mpe is not None:
        rows.append((f"mpe2 simple_spread_v4 ParallelEnv (3 agents, {steps}-step episodes)", mpe, f"encircle ParallelEnv {par / mpe:.1f}x this"))
    threads = 2 if vec[(1024, 2)] >= vec[(1024, 1)] else 1
    trl = torchrl_rows(spec, s, threads)
    if trl is not None:
        rows.append(("TorchRL PettingZooWrapper(parallel_env), rollout()", trl["pz"], ""))
        for e in (1, 64, 1024):
            t = f", {threads} thread{'s' if threads > 1 else ''}" if e >= 1024 else ""
            rows.append((f"encircle.torchrl TorchRLVectorEnv, {e} envs{t}, rollout()", trl[e], f"{trl[e] / trl['pz']:.0f}x PettingZooWrapper; {trl[e] / best_of(vec, e)[0]:.2f}x vector_env"))
    report(spec, s, load, rows)


if __name__ == "__main__":
    main()
