"""Bad input raises a Python exception that names the problem; nothing
panics, and a refused step leaves the episode as it was."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

import encircle
from conftest import SPECS


def fresh(**kw):
    env = encircle.parallel_env(SPECS / "sim1_priority.ron", overrides=["episode.steps=12"], **kw)
    env.reset(seed=2)
    return env


def zeros(env):
    return {a: np.zeros(2, np.float32) for a in env.agents}


def test_wrong_agent_names_and_missing_actions():
    env = fresh()
    with pytest.raises(ValueError, match=r"unknown agents \['robot_9'\]"):
        env.step({**zeros(env), "robot_9": np.zeros(2)})
    with pytest.raises(ValueError, match="no action for 'robot_1'"):
        env.step({"robot_0": np.zeros(2), "robot_2": np.zeros(2)})
    with pytest.raises(KeyError, match="unknown agent 'target'"):
        env.action_space("target")


def test_wrong_shapes_and_non_finite_actions_leave_the_state_alone():
    env = fresh()
    before = env.state()
    with pytest.raises(ValueError, match=r"actions\['robot_0'\]: expected shape \(2,\), got \(3,\)"):
        env.step({**zeros(env), "robot_0": np.zeros(3)})
    with pytest.raises(ValueError, match=r"actions\['robot_2'\]: not finite"):
        env.step({**zeros(env), "robot_2": np.array([np.nan, 0.0])})
    with pytest.raises(ValueError, match=r"accelerations: expected shape \(3, 2\), got \(2, 2\)"):
        env.step({}, accelerations=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="accelerations: not finite"):
        env.step({}, accelerations=np.full((3, 2), np.inf))
    assert np.array_equal(before, env.state()) and env.raw.steps_taken == 0
    # The Rust layer refuses the same without the Python checks.
    with pytest.raises(ValueError, match="the action of robot_1 is not finite"):
        env.raw.step(np.array([[0, 0], [np.nan, 0], [0, 0]], np.float32))
    with pytest.raises(ValueError, match=r"actions: expected shape \(3, 2\), got \(2, 2\)"):
        env.raw.step(np.zeros((2, 2), np.float32))
    assert np.array_equal(before, env.state())


def test_stepping_an_ended_or_unstarted_episode():
    env = fresh()
    while env.agents:
        env.step(zeros(env))
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step({a: np.zeros(2, np.float32) for a in env.possible_agents})
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.raw.step(np.zeros((3, 2), np.float32))
    raw = encircle._encircle.RawEnv(str(SPECS / "sim1_priority.ron"))
    with pytest.raises(RuntimeError, match="before reset"):
        raw.step(np.zeros((3, 2), np.float32))
    with pytest.raises(RuntimeError, match="before reset"):
        raw.observe()


def test_spec_errors_name_the_file_and_field(tmp_path):
    with pytest.raises(ValueError, match="world.nope"):
        encircle.parallel_env(SPECS / "sim1_priority.ron", overrides=["world.nope=1"])
    with pytest.raises(ValueError, match="learner.batch_size"):
        encircle.parallel_env(SPECS / "sim1_priority.ron", overrides=["learner.batch_size=-3"])
    with pytest.raises(ValueError, match="overrides"):
        encircle.parallel_env(SPECS / "sim1_priority.ron", overrides=["no equals sign"])
    with pytest.raises(FileNotFoundError, match="missing.ron"):
        encircle.parallel_env(tmp_path / "missing.ron")
    bad = tmp_path / "bad.ron"
    bad.write_text((SPECS / "sim1_priority.ron").read_text().replace("seed:", "sede:", 1))
    with pytest.raises(ValueError, match="bad.ron"):
        encircle.parallel_env(bad)
    with pytest.raises(ValueError, match="no path named \"nowhere\""):
        encircle.parallel_env(SPECS / "sim2_moving.ron", path="nowhere")
    with pytest.raises(ValueError, match="render_mode"):
        encircle.parallel_env(SPECS / "sim1_priority.ron", render_mode="ascii")
    with pytest.raises(ValueError, match="eval_episode"):
        fresh().reset(options={"eval_episode": -1})


def test_policy_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="not a run directory"):
        encircle.load_policy(tmp_path)
    (tmp_path / "spec.ron").write_text((SPECS / "sim1_priority.ron").read_text())
    with pytest.raises(ValueError, match="cannot load the policies"):
        encircle.load_policy(tmp_path)


def test_a_policy_file_changed_after_its_run_is_refused(tiny_runs, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(tiny_runs["sim3_escaping.ron"], run)
    encircle.load_policy(run)
    actor = run / "policies" / "robot_0.bin"
    data = bytearray(actor.read_bytes())
    data[-1] ^= 1
    actor.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="robot_0.bin"):
        encircle.load_policy(run)
    with pytest.raises(ValueError, match="robot_0.bin"):
        encircle.evaluate(lambda obs: {a: np.zeros(2, dtype=np.float32) for a in obs}, run, tmp_path / "out", episodes=1)
    assert not (tmp_path / "out").exists(), "a refused evaluation writes nothing"


@pytest.mark.parametrize("seed", [-1, 2**64, 2**70, 1.5, "3", True])
def test_bad_seeds_are_a_value_error_naming_the_seed(seed):
    want = r"seed: expected an integer in \[0, 2\*\*64\) or None, got "
    for make in (
        lambda: encircle.parallel_env("sim1_priority", seed=seed),
        lambda: encircle.env("sim1_priority", seed=seed),
        lambda: encircle.SingleAgentEnv("sim1_priority", seed=seed),
        lambda: encircle.vector_env("sim1_priority", 2, seed=seed),
        lambda: fresh().reset(seed=seed),
        lambda: encircle.SingleAgentEnv("sim1_priority").reset(seed=seed),
        lambda: encircle.vector_env("sim1_priority", 2).reset(seed=seed),
    ):
        with pytest.raises(ValueError, match=want) as e:
            make()
        assert repr(seed) in str(e.value)
    # The largest seed is taken.
    encircle.parallel_env("sim1_priority", seed=2**64 - 1).reset(seed=2**64 - 1)


def test_unknown_reset_options_are_refused_by_name():
    env = fresh()
    with pytest.raises(ValueError, match=r"options: unknown keys \['bogus'\]; the keys are \['eval_episode'\]"):
        env.reset(options={"bogus": 1})
    with pytest.raises(ValueError, match=r"unknown keys \['bogus'\]"):
        encircle.SingleAgentEnv("sim1_priority").reset(options={"bogus": 1, "eval_episode": 0})
    with pytest.raises(ValueError, match=r"eval_episode"):
        env.reset(options={"eval_episode": 2**32})
    env.reset(options={"eval_episode": 1})
    env.reset(options={})


def test_single_agent_step_before_reset_says_to_reset():
    env = encircle.SingleAgentEnv("sim1_priority")
    with pytest.raises(RuntimeError, match=r"step\(\) before reset\(\): call reset\(\) before step\(\)"):
        env.step([0.0, 0.0])


def test_vector_actions_of_any_real_dtype_are_taken_and_a_wrong_shape_is_named():
    a = encircle.vector_env("sim1_priority", 2, seed=1)
    b = encircle.vector_env("sim1_priority", 2, seed=1)
    a.reset()
    b.reset()
    act = np.random.default_rng(0).uniform(-1, 1, (2, 3, 2))
    out_a = a.step(act)  # float64
    out_b = b.step(act.astype(np.float32))
    assert all(np.array_equal(x, y) for x, y in zip(out_a[:4], out_b[:4]))
    a.step(act.tolist())
    a.step(np.zeros((2, 3, 2), np.int64))
    with pytest.raises(ValueError, match=r"actions: expected shape \(2, 3, 2\) \(num_envs, agents, 2\), got \(6, 2\)"):
        a.step(np.zeros((6, 2), np.float32))
    with pytest.raises(TypeError, match=r"actions: expected real numbers .* got dtype <U1"):
        a.step(np.full((2, 3, 2), "x"))


def test_metadata_states_the_frame_rate():
    for make in (lambda: encircle.parallel_env("sim1_priority"), lambda: encircle.SingleAgentEnv("sim1_priority")):
        env = make()
        assert env.metadata["render_fps"] == 10  # dt = 0.1 s: one frame a step, in simulated time
    assert encircle.parallel_env("sim1_priority", overrides=["world.dt=0.05"]).metadata["render_fps"] == 20
