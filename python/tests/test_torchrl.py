"""The TorchRL environment over the vector env: TorchRL's own spec check,
rollouts that are the vector env's episodes bit for bit across its
same-step auto-resets, and seeding."""

from __future__ import annotations

import numpy as np
import pytest

import torch
from torchrl.envs.utils import check_env_specs

import encircle
from encircle.torchrl import TorchRLVectorEnv

OVER = ["episode.steps=25"]


def plan_policy(env, plan):
    """A TorchRL policy playing `plan` ((T, E, agents, 2)) step by step."""
    k = [0]
    n = env.robots

    def policy(td):
        a = torch.from_numpy(plan[k[0]])
        td.set((env.group, "action"), a[:, :n])
        if env.learned_target:
            td.set(("target", "action"), a[:, n:])
        k[0] += 1
        return td

    return policy


@pytest.mark.parametrize("name", ["sim1_priority", "sim3_escaping"])
def test_check_env_specs(name):
    # Episodes of 2 steps: the 3-step rollouts cross an auto-reset, with
    # and without break_when_any_done.
    env = TorchRLVectorEnv(name, 4, seed=1, overrides=["episode.steps=2", "eval.steps=Some(20)"])
    check_env_specs(env, break_when_any_done="both")
    check_env_specs(TorchRLVectorEnv(name, 3, seed=2), seed=5)
    td = env.reset()
    assert td[env.group, "observation"].dtype == torch.float32 and td[env.group, "observation"].shape == (4, env.robots, env.vector_env.obs_dims[0])
    assert env.action_spec[env.group, "action"].shape == (4, env.robots, 2)
    assert (env.action_spec[env.group, "action"].space.low == -1).all() and (env.action_spec[env.group, "action"].space.high == 1).all()
    assert set(env.done_keys) >= {"done", "terminated", "truncated", (env.group, "done"), (env.group, "terminated"), (env.group, "truncated")}
    assert env.reward_keys == [(env.group, "reward")] + ([("target", "reward")] if env.learned_target else [])
    assert "target" in env.group_map if name == "sim3_escaping" else env.group_map == {"agents": [f"robot_{i}" for i in range(env.robots)]}


@pytest.mark.parametrize("name", ["sim1_priority", "sim3_escaping"])
def test_rollout_is_the_vector_env_bit_for_bit(name):
    e, steps, seed = 3, 60, 11  # two auto-resets per sub-environment
    vec = encircle.vector_env(name, e, seed=seed, overrides=OVER)
    rng = np.random.default_rng(4)
    plan = rng.uniform(-1, 1, (steps, e, len(vec.agents), 2)).astype(np.float32)
    obs0, infos0 = vec.reset()
    raw = [vec.step(a) for a in plan]
    env = TorchRLVectorEnv(name, e, seed=seed, overrides=OVER)
    data = env.rollout(steps, plan_policy(env, plan), break_when_any_done=False)
    assert data.batch_size == (e, steps)
    g, n = env.group, env.robots
    assert np.array_equal(data[g, "observation"][:, 0].numpy(), obs0)
    ended = 0
    for t, (o, r, term, trunc, info) in enumerate(raw):
        nxt = data["next"][:, t]
        # The true next observation, the episode's last where it ended ...
        assert np.array_equal(nxt[g, "observation"].numpy(), info["final_obs"]), f"step {t}"
        assert np.array_equal(nxt[g, "reward"].squeeze(-1).numpy(), r[:, :n].astype(np.float32))
        assert np.array_equal(nxt["terminated"].squeeze(-1).numpy(), term) and np.array_equal(nxt["truncated"].squeeze(-1).numpy(), trunc)
        assert np.array_equal(nxt["done"].squeeze(-1).numpy(), term | trunc)
        assert np.array_equal(nxt[g, "done"].squeeze(-1).numpy(), np.repeat((term | trunc)[:, None], n, 1))
        if env.learned_target:
            assert np.array_equal(nxt["target", "observation"][:, 0].numpy(), info["final_target_obs"])
            assert np.array_equal(nxt["target", "reward"][:, 0, 0].numpy(), r[:, n].astype(np.float32))
        # ... and the next step starts from what the vector env returned
        # (the new episode's first observation where it reset).
        if t + 1 < steps:
            assert np.array_equal(data[g, "observation"][:, t + 1].numpy(), o), f"step {t + 1}"
            assert not data["done"][:, t + 1].any()
            if env.learned_target:
                assert np.array_equal(data["target", "observation"][:, t + 1, 0].numpy(), info["target_obs"])
        ended += int((term | trunc).sum())
    assert ended == 2 * e


def test_seeds_give_identical_rollouts():
    def rollout(env, seed=None):
        if seed is not None:
            env.set_seed(seed)
        plan = np.random.default_rng(0).uniform(-1, 1, (30, 2, len(env.vector_env.agents), 2)).astype(np.float32)
        return env.rollout(30, plan_policy(env, plan), break_when_any_done=False)

    a = rollout(TorchRLVectorEnv("sim2_moving", 2, seed=5, overrides=OVER))
    b = rollout(TorchRLVectorEnv("sim2_moving", 2, seed=5, overrides=OVER))
    assert (a == b).all()
    other = TorchRLVectorEnv("sim2_moving", 2, seed=9, overrides=OVER)
    assert not (rollout(other) == a).all()
    # set_seed(s) before the reset is the seed given at construction.
    assert (rollout(other, seed=5) == a).all()
    # Threads change no bit (1,024 environments: blocks of 512 on 2 threads).
    one = TorchRLVectorEnv("sim1_priority", 1024, seed=3, overrides=OVER, threads=1)
    two = TorchRLVectorEnv("sim1_priority", 1024, seed=3, overrides=OVER, threads=2)
    assert (one.rollout(30, break_when_any_done=False, policy=lambda td: td.set(("agents", "action"), torch.full((1024, 3, 2), 0.5))) ==
            two.rollout(30, break_when_any_done=False, policy=lambda td: td.set(("agents", "action"), torch.full((1024, 3, 2), 0.5)))).all()


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # torchrl.collectors on import
def test_collector_and_misuse():
    from torchrl.collectors import Collector  # SyncDataCollector before torchrl 0.15

    env = TorchRLVectorEnv("sim1_priority", 4, seed=1, overrides=OVER)
    collector = Collector(env, None, frames_per_batch=4 * 30, total_frames=4 * 60)
    batches = list(collector)
    assert len(batches) == 2 and batches[0].batch_size == (4, 30)
    # Every sub-environment ended at step 25 and went on from its next
    # episode's first observation, not its last.
    b = batches[0]
    assert b["next", "done"][:, 24].all() and not b["next", "done"][:, :24].any()
    assert not torch.equal(b["agents", "observation"][:, 25], b["next", "agents", "observation"][:, 24])
    collector.shutdown()

    env = TorchRLVectorEnv("sim1_priority", 2, seed=1, overrides=["episode.steps=1", "eval.steps=Some(20)"])
    td = env.reset()
    td = env.rand_action(td)
    td = env.step(td)
    assert td["next", "done"].all()
    with pytest.raises(RuntimeError, match=r"sub-environments \[0, 1\] are done: reset them first"):
        env.step(td)
    with pytest.raises(ValueError, match="device"):
        TorchRLVectorEnv("sim1_priority", 2, device="cuda")
