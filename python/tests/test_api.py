"""The ecosystem's own conformance tests: PettingZoo's parallel API, seed
and render tests, its AEC API test through PettingZoo's conversion, and
Gymnasium's env checker on the single-agent view. Warnings count as
failures: the PettingZoo tests report most problems as warnings."""

from __future__ import annotations

import re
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


@pytest.fixture
def pettingzoo_probe(monkeypatch):
    """PettingZoo's API tests check that reset takes options by passing a
    key of their own, options={"options": 1}, which encircle refuses as it
    refuses any key it does not know: here that one key is known."""
    monkeypatch.setattr(encircle.parallel, "RESET_OPTIONS", (*encircle.parallel.RESET_OPTIONS, "options"))


@pytest.mark.usefixtures("pettingzoo_probe")
@pytest.mark.parametrize("name", ALL_SPECS)
def test_parallel_api(name):
    parallel_api_test(short(name), num_cycles=200)


@pytest.mark.parametrize("name", ALL_SPECS)
def test_parallel_seed(name):
    parallel_seed_test(lambda: short(name), num_cycles=100)


@pytest.mark.usefixtures("pettingzoo_probe")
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


@pytest.mark.parametrize("name", ALL_SPECS + ["sim2_moving.ron:circle"])
def test_state_is_the_whole_world_inside_state_space(name):
    name, _, path = name.partition(":")
    from pettingzoo.test import state_test

    make = lambda: encircle.env(SPECS / name, overrides=["episode.steps=80"], path=path or None)  # noqa: E731
    # Sim III's target is `target` and sees more than a robot (as above).
    warnings.filterwarnings("ignore", message="We recommend agents to be named")
    state_test(make(), short(name, path=path or None), num_cycles=60)
    env = short(name, path=path or None)
    env.reset(seed=2)
    n, m = env.raw.robots, env.raw.layout()[2].shape[0]
    motion = {"sim1": 0, "sim2": 2 if path else 3, "sim3": 0}[name[:4]]
    assert env.state_space.shape == (4 * n + 4 + 3 * m + 1 + motion,) and env.state_space.dtype == np.float32
    spec = env.spec_ron()
    half = float(re.search(r"arena_size: ([0-9.]+)", spec).group(1)) / 2
    v = float(re.search(r"robot: \(.*?max_speed: ([0-9.]+)", spec, re.S).group(1))
    rng = np.random.default_rng(0)
    while env.agents:
        s = env.state()
        assert s.dtype == np.float32 and env.state_space.contains(s)
        rp, rv, tp, tv = env.raw.state()
        # Every body's position and velocity, the obstacles, the progress.
        want = np.concatenate([np.hstack([rp / half, rv / v]).ravel(), tp / half, tv / v]).astype(np.float32)
        assert np.array_equal(s[: 4 * n + 4], want)
        _, _, obstacles = env.raw.layout()
        assert np.array_equal(s[4 * n + 4 : 4 * n + 4 + 3 * m], (obstacles / half).astype(np.float32).ravel())
        assert s[4 * n + 4 + 3 * m] == np.float32(env.raw.steps_taken / env.max_steps)
        if path:
            t = env.raw.steps_taken * env.raw.dt
            assert np.allclose(s[-2:], [np.cos(2 * np.pi * t / 30.0), np.sin(2 * np.pi * t / 30.0)], atol=1e-5)
        env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})


def test_a_random_velocity_target_s_state_holds_what_it_tracks():
    # Two environments in the same world, one with the target's driver
    # phase shifted: the bodies agree at the start, the state does not.
    env = short("sim2_moving.ron")
    env.reset(seed=4)
    first = env.state()
    assert first[-1] == 0.0 and not first[-3:-1].any(), "before the first draw: nothing tracked"
    env.step({a: np.zeros(2, np.float32) for a in env.agents})
    s = env.state()
    assert 0 < s[-1] < 1 and np.linalg.norm(s[-3:-1]) > 0, "a desired velocity drawn, steps left before the next"
    assert np.linalg.norm(s[-3:-1]) <= env.state_space.high[-2] * np.sqrt(2)
