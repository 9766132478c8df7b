"""The vector API: sub-environment i is a lone environment seeded seed + i,
across auto-resets, whatever the thread count."""

from __future__ import annotations

import numpy as np
import pytest

import encircle
from conftest import SPECS


def random_actions(rng, e, a):
    return rng.uniform(-1, 1, size=(e, a, 2)).astype(np.float32)


@pytest.mark.parametrize("name", ["sim1_priority.ron", "sim3_escaping.ron"])
def test_sub_environments_are_lone_environments_across_resets(name):
    over = ["episode.steps=25"]
    e, seed, steps = 3, 11, 60  # more than two episodes each
    vec = encircle.vector_env(SPECS / name, e, seed=seed, overrides=over)
    rng = np.random.default_rng(0)
    plan = [random_actions(rng, e, len(vec.agents)) for _ in range(steps)]
    obs, infos = vec.reset()
    record = [(obs, infos.get("target_obs"))]
    results = []
    for a in plan:
        results.append(vec.step(a))
    for i in range(e):
        lone = encircle.parallel_env(SPECS / name, seed=seed + i, overrides=over)
        o, _ = lone.reset()
        assert np.array_equal(o["robot_0"], record[0][0][i, 0])
        for t, a in enumerate(plan):
            acts = {ag: a[i, k] for k, ag in enumerate(lone.possible_agents)}
            o, r, term, trunc, _ = lone.step(acts)
            vo, vr, vterm, vtrunc, vinf = results[t]
            assert np.array_equal(np.stack([o[f"robot_{k}"] for k in range(vec.robots)]), vinf["final_obs"][i]), f"env {i} step {t}"
            assert np.array_equal(np.array([r[ag] for ag in lone.possible_agents]), vr[i])
            assert (term["robot_0"], trunc["robot_0"]) == (vterm[i], vtrunc[i])
            if "target" in o:
                assert np.array_equal(o["target"], vinf["final_target_obs"][i])
            if term["robot_0"] or trunc["robot_0"]:
                o, _ = lone.reset()
                assert np.array_equal(np.stack([o[f"robot_{k}"] for k in range(vec.robots)]), vo[i]), "auto-reset: the next episode's first observation"
            else:
                assert np.array_equal(vo[i], vinf["final_obs"][i])


def test_threads_change_no_bit():
    # 600 environments: up to 3 threads (at least 256 environments each),
    # sharing out chunks of the step.
    e = 600
    outs = []
    for threads in (1, 2, 3):
        vec = encircle.vector_env(SPECS / "sim2_moving.ron", e, seed=3, overrides=["episode.steps=10"], threads=threads)
        vec.reset()
        r = np.random.default_rng(1)
        outs.append([vec.step(random_actions(r, e, len(vec.agents))) for _ in range(25)])
    for other in outs[1:]:
        for a, b in zip(outs[0], other):
            assert all(np.array_equal(x, y) for x, y in zip(a[:4], b[:4])) and np.array_equal(a[4]["final_obs"], b[4]["final_obs"])


def test_vector_input_errors_name_the_problem():
    with pytest.raises(ValueError, match="num_envs"):
        encircle.vector_env(SPECS / "sim1_priority.ron", 0)
    vec = encircle.vector_env(SPECS / "sim1_priority.ron", 2)
    with pytest.raises(RuntimeError, match="before reset"):
        vec.step(np.zeros((2, 3, 2), np.float32))
    vec.reset()
    with pytest.raises(ValueError, match=r"expected shape \(2, 3, 2\)"):
        vec.step(np.zeros((2, 4, 2), np.float32))
    bad = np.zeros((2, 3, 2), np.float32)
    bad[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="sub-environment 1: the action of robot_2 is not finite"):
        vec.step(bad)
    # Checked before any sub-environment moves: the refused step left them
    # all as they were, on one thread or on a pool's (600 environments).
    for threads, e in ((1, 2), (2, 600)):
        v = encircle.vector_env(SPECS / "sim1_priority.ron", e, seed=4, threads=threads)
        twin = encircle.vector_env(SPECS / "sim1_priority.ron", e, seed=4)
        v.reset()
        twin.reset()
        bad = np.full((e, 3, 2), 0.5, np.float32)
        bad[e - 1, 0, 1] = np.inf
        with pytest.raises(ValueError, match=rf"sub-environment {e - 1}: the action of robot_0 is not finite \(0.5, inf\)"):
            v.step(bad)
        good = np.full((e, 3, 2), 0.5, np.float32)
        assert np.array_equal(v.step(good)[0], twin.step(good)[0])
    # The Rust layer takes no F-ordered actions (their memory order is not the rows').
    with pytest.raises(ValueError, match="C-contiguous"):
        vec._raw.step(np.asfortranarray(np.zeros((2, 3, 2), np.float32)))


@pytest.mark.parametrize("name", ["sim1_priority.ron", "sim3_escaping.ron"])
def test_step_into_writes_what_step_and_observe_return(name):
    over = ["episode.steps=30"]
    a = encircle._encircle.RawEnv(str(SPECS / name), over, None, 4)
    b = encircle._encircle.RawEnv(str(SPECS / name), over, None, 4)
    a.reset()
    b.reset()
    n, dims = a.robots, a.obs_dims
    obs = np.zeros((n, dims[0]), np.float32)
    rew = np.zeros(len(dims))
    target = np.zeros(dims[-1], np.float32) if a.learned_target else None
    rng = np.random.default_rng(2)
    while not a.ended:
        act = rng.uniform(-1, 1, (len(dims), 2)).astype(np.float32)
        ends = a.step_into(act, obs, rew, target)
        r, term, trunc = b.step(act)
        o = b.observe()
        assert ends == (term, trunc) and np.array_equal(rew, r)
        assert np.array_equal(obs, np.stack(o[:n])) and (target is None or np.array_equal(target, o[n]))
    with pytest.raises(RuntimeError, match="after the episode ended"):
        a.step_into(act, obs, rew, target)
    a.reset()
    with pytest.raises(ValueError, match=r"robot_obs: expected shape"):
        a.step_into(act, np.zeros((n, 3), np.float32), rew, target)
    # A refused output array is refused before the world moves.
    with pytest.raises(ValueError, match="robot_obs: expected a C-contiguous array"):
        a.step_into(act, np.zeros((dims[0], n), np.float32).T, rew, target)
    assert a.steps_taken == 0


@pytest.mark.parametrize("name", ["sim1_priority.ron", "sim3_escaping.ron"])
def test_step_bound_is_step_into_on_bound_arrays(name):
    over = ["episode.steps=30"]
    a = encircle._encircle.RawEnv(str(SPECS / name), over, None, 4)
    b = encircle._encircle.RawEnv(str(SPECS / name), over, None, 4)
    n, dims = a.robots, a.obs_dims
    act = np.zeros((len(dims), 2), np.float32)
    obs = np.zeros((n, dims[0]), np.float32)
    rew = np.zeros(len(dims))
    target = np.zeros(dims[-1], np.float32) if a.learned_target else None
    with pytest.raises(RuntimeError, match="before bind"):
        a.step_bound()
    a.bind(act, obs, rew, target)
    a.reset()
    b.reset()
    a.observe_bound()
    assert np.array_equal(obs, np.stack(b.observe()[:n]))
    obs_b, rew_b = np.zeros_like(obs), np.zeros_like(rew)
    target_b = None if target is None else np.zeros_like(target)
    rng = np.random.default_rng(2)
    for _ in range(2):  # two episodes, the second after a reset
        while not a.ended:
            act[...] = rng.uniform(-1, 1, act.shape)  # written in place: the bound array
            ends = a.step_bound()
            assert ends == b.step_into(act, obs_b, rew_b, target_b)
            assert np.array_equal(obs, obs_b) and np.array_equal(rew, rew_b) and (target is None or np.array_equal(target, target_b))
        with pytest.raises(RuntimeError, match="after the episode ended"):
            a.step_bound()
        a.reset()
        b.reset()
    # What would make the unchecked access unsound is refused: arrays that
    # share memory, read-only outputs, and arrays changed after bind().
    ro = np.zeros_like(obs)
    ro.flags.writeable = False
    with pytest.raises(ValueError, match="read-only"):
        a.bind(act, ro, rew, target)
    shared = np.zeros((n + 1) * dims[0], np.float32)
    with pytest.raises(ValueError, match="share memory"):
        a.bind(shared[: 2 * len(dims)].reshape(len(dims), 2), shared[: n * dims[0]].reshape(n, dims[0]), rew, target)
    a.bind(act, obs, rew, target)
    obs.flags.writeable = False
    with pytest.raises(ValueError, match="bind\\(\\) them again"):
        a.step_bound()
    obs.flags.writeable = True
    obs.shape = (dims[0], n)
    with pytest.raises(ValueError, match="robot_obs: expected shape"):
        a.step_bound()
    assert a.steps_taken == 0, "a refused step leaves the world as it was"


@pytest.mark.parametrize("name", ["sim1_priority", "sim3_escaping"])
def test_the_vector_env_follows_gymnasium_s_vector_conventions(name):
    import gymnasium
    from gymnasium.vector import AutoresetMode
    from gymnasium.vector.utils import batch_space

    e = 3
    vec = encircle.vector_env(name, e, seed=2, overrides=["episode.steps=25"])
    lone = encircle.parallel_env(name)
    n, agents = vec.robots, len(vec.agents)
    assert isinstance(vec, gymnasium.vector.VectorEnv) and vec.unwrapped is vec
    assert vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert vec.single_observation_space == gymnasium.spaces.Box(
        np.tile(lone.observation_space("robot_0").low, (n, 1)), np.tile(lone.observation_space("robot_0").high, (n, 1)), dtype=np.float32
    )
    assert vec.single_action_space == gymnasium.spaces.Box(-1, 1, (agents, 2), np.float32)
    assert vec.observation_space == batch_space(vec.single_observation_space, e)
    assert vec.action_space == batch_space(vec.single_action_space, e)
    learned = "target" in vec.agents
    if learned:
        assert vec.single_target_observation_space == lone.observation_space("target")
    obs, infos = vec.reset(seed=[7, 8, 9])
    twin = encircle.vector_env(name, e, seed=7, overrides=["episode.steps=25"])
    assert np.array_equal(obs, twin.reset()[0]), "seeds [s, s + 1, ...] are seed s"
    assert vec.observation_space.contains(obs)
    vec.action_space.seed(0)
    ended = 0
    for _ in range(60):
        a = vec.action_space.sample()
        obs, rew, term, trunc, infos = vec.step(a)
        assert np.array_equal(obs, twin.step(a)[0])
        assert vec.observation_space.contains(obs) and rew.shape == (e, agents)
        assert term.shape == trunc.shape == (e,) and term.dtype == trunc.dtype == bool
        mask = infos["_final_obs"]
        assert np.array_equal(mask, term | trunc)
        assert vec.observation_space.contains(infos["final_obs"])
        assert np.array_equal(infos["final_obs"][~mask], obs[~mask]), "the sub-environments that did not end did not reset"
        if learned:
            assert vec.target_observation_space.contains(infos["target_obs"]) and np.array_equal(infos["_final_target_obs"], mask)
        ended += mask.sum()
    assert ended >= e
    # Gymnasium's vector wrappers take it and read its autoreset mode: the
    # episode statistics count every step of a same-step reset episode
    # (the team's reward, summed over the agents, as the return).
    V = gymnasium.wrappers.vector
    wrapped = V.RecordEpisodeStatistics(V.TransformReward(V.ClipAction(vec), lambda r: r.sum(axis=1)))
    wrapped.reset(seed=1)
    returns = np.zeros(e)
    for t in range(25):
        _, r, _, trunc, infos = wrapped.step(np.full((e, agents, 2), 3.0))
        returns += r
    assert trunc.all() and np.array_equal(infos["episode"]["l"], [25] * e) and np.allclose(infos["episode"]["r"], returns)
    with pytest.raises(ValueError, match=r"seed: sub-environment i is seeded seed \+ i"):
        vec.reset(seed=[1, 5, 9])
    with pytest.raises(ValueError, match=r"options: unknown keys \['eval_episode'\]"):
        vec.reset(options={"eval_episode": 0})
    vec.close()
    assert vec.closed


def test_a_forked_child_steps_on_threads_of_its_own():
    # The helper threads do not survive a fork: the child's copy starts its
    # own and steps as the parent does.
    import os
    import pickle

    e = 600
    vec = encircle.vector_env(SPECS / "sim1_priority.ron", e, seed=6, threads=2)
    vec.reset()
    a = np.full((e, 3, 2), 0.3, np.float32)
    vec.step(a)
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child
        try:
            out = vec.step(a)[0]
            os.write(w, pickle.dumps(out))
        finally:
            os._exit(0)
    os.close(w)
    with os.fdopen(r, "rb") as f:
        child = pickle.loads(f.read())
    os.waitpid(pid, 0)
    assert np.array_equal(child, vec.step(a)[0])
