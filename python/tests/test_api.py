"""The ecosystem's own conformance tests: PettingZoo's parallel API, seed
and render tests, its AEC API test through PettingZoo's conversion, and
Gymnasium's env checker on the single-agent view. Warnings count as
failures: the PettingZoo tests report most problems as warnings."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, render_test, seed_test

import encircle
from conftest import ALL_SPECS, SPECS

def short(name, **kw):
    return encircle.parallel_env(SPECS / name, overrides=["episode.steps=80"], **kw)


@pytest.fixture(autouse=True)
def warnings_fail():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


@pytest.mark.parametrize("name", ALL_SPECS)
def test_parallel_api(name):
    parallel_api_test(short(name), num_cycles=200)


@pytest.mark.parametrize("name", ALL_SPECS)
def test_parallel_seed(name):
    parallel_seed_test(lambda: short(name), num_cycles=100)


@pytest.mark.parametrize("name", ["sim1_priority.ron", "sim3_escaping.ron"])
def test_aec_api_and_seed(name):
    # The Sim III target is `target` (one of its kind), not `<name>_<number>`,
    # Its observation is not a robot's.
    warnings.filterwarnings("ignore", message="We recommend agents to be named")
    warnings.filterwarnings("ignore", message="Agents have different observation space sizes")
    warnings.filterwarnings("ignore", message="Observations are different shapes")
    api_test(encircle.env(SPECS / name, overrides=["episode.steps=80"]), num_cycles=100)
    seed_test(lambda: encircle.env(SPECS / name, overrides=["episode.steps=80"]), num_cycles=50)


def test_render():
    def make(render_mode=None):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # 'human' is asked for once, and refused politely
            return encircle.env(SPECS / "sim2_moving.ron", overrides=["episode.steps=80"], render_mode=render_mode)

    render_test(make)
    env = short("sim2_moving.ron", render_mode="rgb_array")
    env.reset(seed=3)
    first = env.render()
    env.step({a: np.zeros(2, np.float32) for a in env.agents})
    second = env.render()
    assert first.shape == second.shape and first.shape[2] == 3 and first.dtype == np.uint8
    assert (first != second).any(), "a step changes the frame (header, time, bodies)"
    assert (first < 128).any() and (first == 255).any(), "the frame has ink and background"


@pytest.mark.parametrize("agent,others", [("robot_0", "baseline"), ("robot_1", "do_nothing"), ("target", "baseline")])
def test_gymnasium_single_agent_view(agent, others):
    name = "sim3_escaping.ron" if agent == "target" else "sim1_priority.ron"
    env = encircle.SingleAgentEnv(SPECS / name, agent=agent, others=others, overrides=["episode.steps=80"])
    gymnasium.utils.env_checker.check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=5)
    assert env.observation_space.contains(obs) and "contacts" in info


def test_spaces_and_agents_are_documented():
    for name in ALL_SPECS:
        env = encircle.parallel_env(SPECS / name)
        learned = name.startswith("sim3")
        n = 4 if name.startswith(("sim2", "sim3")) else 3
        assert env.possible_agents == [f"robot_{i}" for i in range(n)] + (["target"] if learned else [])
        obs, infos = env.reset(seed=1)
        for a in env.possible_agents:
            space = env.observation_space(a)
            assert space.dtype == np.float32 and obs[a].dtype == np.float32 and space.contains(obs[a])
            assert env.action_space(a) == gymnasium.spaces.Box(-1, 1, (2,), np.float32)
        m = env.raw.layout()[2].shape[0]
        assert env.observation_space("robot_0").shape == (19 + 3 * m,)
        if learned:
            assert env.observation_space("target").shape == (4 + 4 * n + 3 * m,)
        assert set(infos["robot_0"]) >= {"e_rho", "e_phi", "e_omega", "contacts", "enclosed", "within", "step", "time", "reward_rho", "reward_collision"}
