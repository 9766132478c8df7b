"""Pickling and copying: every environment class pickles and deep-copies at
any point (before the first reset, mid-episode, after the end, on an
evaluation episode), and the copy goes on bit for bit as the original over
the rest of the episode and the episodes after it; SuperSuit's vector
environments, which copy the environment into each sub-environment (and
into worker processes), run on it."""

from __future__ import annotations

import copy
import pickle

import cloudpickle
import numpy as np
import pytest

import encircle
from encircle import _encircle

SHORT = ["episode.steps=30", "eval.steps=Some(30)"]
COPIERS = {
    "deepcopy": copy.deepcopy,
    "pickle": lambda e: pickle.loads(pickle.dumps(e)),
    "cloudpickle": lambda e: cloudpickle.loads(cloudpickle.dumps(e)),
}


def bits(x):
    """`x` (arrays, numbers, dicts, tuples) as a value whose equality is
    bit-for-bit equality (pickle's bytes also depend on which objects are
    shared, not only on their values)."""
    if isinstance(x, np.ndarray):
        return (x.dtype.str, x.shape, x.tobytes())
    if isinstance(x, dict):
        return tuple((k, bits(v)) for k, v in x.items())
    if isinstance(x, (list, tuple)):
        return tuple(bits(v) for v in x)
    if isinstance(x, (float, np.floating)):
        return ("float", float(x).hex())
    return (type(x).__name__, x)


def actions(env, rng):
    return {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.possible_agents}


def parallel_run(env, rng, steps):
    """`steps` steps of random actions (resetting when an episode ends):
    every output, state and frame, as bytes."""
    out = []
    for _ in range(steps):
        if not env.agents:
            out.append(bits(env.reset()))
            continue
        out.append(bits(env.step(actions(env, rng))))
        out.append(env.state().tobytes() + b"".join(a.tobytes() for a in env.raw.state()))
        if env.render_mode == "rgb_array":
            out.append(env.render().tobytes())
    return out


@pytest.mark.parametrize("how", sorted(COPIERS))
@pytest.mark.parametrize("name", ["sim1_priority", "sim2_moving", "sim3_escaping"])
def test_a_parallel_env_copied_mid_episode_goes_on_bit_for_bit(name, how):
    env = encircle.parallel_env(name, seed=4, overrides=SHORT)
    env.reset(seed=7)
    rng = np.random.default_rng(1)
    for _ in range(17):
        env.step(actions(env, rng))
    twin = COPIERS[how](env)
    assert twin.raw.steps_taken == 17 and twin.agents == env.agents and twin.raw.seed == 7
    # Over the rest of this episode and two more (their spawns are the
    # training stream's next draws).
    ra, rb = np.random.default_rng(2), np.random.default_rng(2)
    assert parallel_run(env, ra, 80) == parallel_run(twin, rb, 80)


@pytest.mark.parametrize("when", ["fresh", "ended", "eval", "rendered"])
def test_a_copy_at_any_point_goes_on_bit_for_bit(when):
    env = encircle.parallel_env("sim2_moving", seed=3, overrides=SHORT, render_mode="rgb_array" if when == "rendered" else None)
    rng = np.random.default_rng(5)
    if when == "ended":
        env.reset()
        while env.agents:
            env.step(actions(env, rng))
    elif when == "eval":
        env.reset(options={"eval_episode": 2})
        for _ in range(9):
            env.step(actions(env, rng))
    elif when == "rendered":
        env.reset()
        for _ in range(5):
            env.step(actions(env, rng))
    twin = pickle.loads(pickle.dumps(env))
    if when == "fresh":
        with pytest.raises(RuntimeError, match="before reset"):
            twin.raw.observe()
    if when == "ended":
        with pytest.raises(RuntimeError, match="after the episode ended"):
            twin.raw.step(np.zeros((4, 2), np.float32))
    if when == "rendered":
        assert np.array_equal(twin.render(), env.render())
    ra, rb = np.random.default_rng(6), np.random.default_rng(6)
    assert parallel_run(env, ra, 70) == parallel_run(twin, rb, 70)
    # An evaluation episode's copy goes back to the training stream too.
    assert bits(env.reset()) == bits(twin.reset())


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_the_aec_env_copied_mid_cycle_goes_on_bit_for_bit(how):
    env = encircle.env("sim3_escaping", seed=2, overrides=SHORT)
    env.reset(seed=9)
    rng = np.random.default_rng(3)
    for _ in range(23):  # not a multiple of the 5 agents: mid-cycle
        env.step(rng.uniform(-1, 1, 2).astype(np.float32))
    twin = COPIERS[how](env)
    assert twin.agent_selection == env.agent_selection
    trace = {}
    for e in (env, twin):
        r = np.random.default_rng(4)
        seen = []
        for agent in e.agent_iter(200):
            obs, rew, term, trunc, info = e.last()
            seen.append(bits((agent, obs, rew, term, trunc, info, e.state())))
            e.step(None if term or trunc else r.uniform(-1, 1, 2).astype(np.float32))
        trace[id(e)] = seen
    assert trace[id(env)] == trace[id(twin)] and len(trace[id(env)]) > 30


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_the_single_agent_view_copied_mid_episode_goes_on_bit_for_bit(how):
    env = encircle.SingleAgentEnv("sim1_priority", agent="robot_1", others="baseline", seed=2, overrides=SHORT)
    env.reset(seed=8)
    env.action_space.seed(0)
    for _ in range(11):
        env.step(env.action_space.sample())
    twin = COPIERS[how](env)
    out = {}
    for e in (env, twin):
        r = np.random.default_rng(1)
        seen = []
        for _ in range(60):
            obs, rew, term, trunc, info = e.step(r.uniform(-1, 1, 2).astype(np.float32))
            seen.append(bits((obs, rew, term, trunc, info)))
            if term or trunc:
                seen.append(bits(e.reset()))
        out[id(e)] = seen
    assert out[id(env)] == out[id(twin)]


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
@pytest.mark.parametrize("name", ["sim1_priority", "sim3_escaping"])
def test_the_vector_env_copied_mid_run_goes_on_bit_for_bit(name, how):
    vec = encircle.vector_env(name, 3, seed=5, overrides=SHORT)
    vec.reset()
    rng = np.random.default_rng(0)
    shape = (3, len(vec.agents), 2)
    for _ in range(41):  # past the first auto-reset
        vec.step(rng.uniform(-1, 1, shape).astype(np.float32))
    twin = COPIERS[how](vec)
    assert twin.seeds == vec.seeds
    for _ in range(70):
        a = rng.uniform(-1, 1, shape).astype(np.float32)
        assert bits(vec.step(a)) == bits(twin.step(a))


def test_bad_bytes_are_refused_by_name():
    env = encircle.parallel_env("sim1_priority", overrides=SHORT)
    env.reset()
    env.step(actions(env, np.random.default_rng(0)))
    raw = env.raw.snapshot()
    with pytest.raises(ValueError, match="cannot restore the environment from these bytes: at byte 0"):
        _encircle.RawEnv.from_snapshot(b"nonsense")
    with pytest.raises(ValueError, match="cannot restore the environment"):
        _encircle.RawEnv.from_snapshot(raw[:-5])
    with pytest.raises(ValueError, match="bytes after the end"):
        _encircle.RawEnv.from_snapshot(raw + b"\0")
    with pytest.raises(ValueError, match="expected section \"VENV\""):
        _encircle.RawVectorEnv.from_snapshot(raw)


def lone_rows(name, seed, steps, plan):
    """What SuperSuit's sub-environment seeded `seed` returns over `plan`:
    its agents' rows, with the same-step reset SuperSuit does."""
    env = encircle.parallel_env(name, overrides=SHORT)
    obs, _ = env.reset(seed=seed)
    rows = [np.stack([obs[a] for a in env.possible_agents])]
    for a in plan:
        obs, rew, term, trunc, _ = env.step({ag: a[k] for k, ag in enumerate(env.possible_agents)})
        if not env.agents:
            obs, _ = env.reset()
        rows.append(np.stack([obs[ag] for ag in env.possible_agents]))
    return rows


@pytest.mark.parametrize("num_cpus", [0, 2])
def test_supersuit_concat_vec_envs_runs_the_sub_environments_bit_for_bit(num_cpus):
    ss = pytest.importorskip("supersuit")
    name, copies, seed, steps = "sim1_priority", 4, 10, 70
    vec = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(encircle.parallel_env(name, overrides=SHORT)), copies, num_cpus=num_cpus, base_class="gymnasium")
    try:
        n = 3
        assert vec.num_envs == copies * n
        rng = np.random.default_rng(0)
        plan = rng.uniform(-1, 1, (steps, copies * n, 2)).astype(np.float32)
        obs, _ = vec.reset(seed=seed)
        got = [obs]
        for a in plan:
            obs, rew, term, trunc, infos = vec.step(a)
            got.append(obs)
    finally:
        vec.close()
    # SuperSuit seeds copy j of worker w with seed + w + j (one worker
    # holding every copy when num_cpus is 0).
    per = copies if num_cpus == 0 else copies // num_cpus
    for c in range(copies):
        w, j = divmod(c, per)
        want = lone_rows(name, seed + w + j, steps, plan[:, c * n:(c + 1) * n])
        for t in range(steps + 1):
            assert np.array_equal(got[t][c * n:(c + 1) * n], want[t]), f"copy {c} step {t}"
