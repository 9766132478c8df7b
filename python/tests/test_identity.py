"""Bit-identity with the command line: the same run and evaluation episode,
driven from Python by the run's own policies or by the baseline's
commands, gives exactly the trajectory and metrics that `encircle eval`
wrote: float64 positions bit for bit against the recorded episode, and the
CSV files byte for byte."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

import encircle
from encircle import _encircle


def f6(x):
    return f"{x:.6f}"


def drive(run, episode, driver, path=None):
    """Plays evaluation episode `episode` of `run` from Python; returns the
    positions per step and the per-robot metrics `eval` aggregates."""
    env = encircle.parallel_env(run, path=path)
    policy = encircle.load_policy(run)
    baseline = encircle.baseline_policy(env)
    obs, infos = env.reset(options={"eval_episode": episode})
    n = env.raw.robots
    steps = [env.raw.state()]
    times = [infos["robot_0"]["time"]]
    sums = np.zeros(n)
    contacts = np.zeros(n, dtype=np.int64)
    reward = np.zeros(n)
    while env.agents:
        actions = policy(obs)
        if driver == "learned":
            obs, rew, term, trunc, infos = env.step(actions)
        else:
            acc = baseline.accelerations() if driver == "baseline" else np.zeros((n, 2))
            target = {k: v for k, v in actions.items() if k == "target"}
            obs, rew, term, trunc, infos = env.step(target, accelerations=acc)
        steps.append(env.raw.state())
        times.append(infos["robot_0"]["time"])
        for i in range(n):
            r = infos[f"robot_{i}"]
            sums[i] += abs(r["e_rho"])
            contacts[i] += r["contacts"]
            reward[i] += rew[f"robot_{i}"]
    k = len(steps) - 1
    final = {f: np.array([abs(infos[f"robot_{i}"][f]) for i in range(n)]) for f in ("e_rho", "e_phi", "e_omega")}
    return env, steps, times, {"steps": k, "final": final, "mean_abs_e_rho": sums / k, "collisions": contacts, "reward": reward, "enclosed": infos["robot_0"]["enclosed"]}


def trajectory_rows(env, episode, steps, times):
    radii, target_radius, obstacles = env.raw.layout()
    rows = []
    for s, ((rp, _, tp, _), t) in enumerate(zip(steps, times)):
        rows.append([episode, s, f6(t), "target", f6(tp[0]), f6(tp[1]), f6(target_radius)])
        rows += [[episode, s, f6(t), f"robot_{i}", f6(p[0]), f6(p[1]), f6(radii[i])] for i, p in enumerate(rp)]
        if s == 0:
            rows += [[episode, 0, f6(t), f"obstacle_{k}", f6(o[0]), f6(o[1]), f6(o[2])] for k, o in enumerate(obstacles)]
    return rows


def csv_text(header, rows):
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


CASES = [("sim3_escaping.ron", None), ("sim2_moving.ron", None), ("sim2_moving.ron", "figure_eight")]


@pytest.mark.parametrize("name,path", CASES)
@pytest.mark.parametrize("driver", ["learned", "baseline", "do_nothing"])
def test_python_episodes_are_the_recorded_eval_episodes_bit_for_bit(tiny_runs, name, path, driver):
    run = tiny_runs[name]
    for episode in range(3):
        _, steps, _, m = drive(run, episode, driver, path)
        ref = _encircle.record_eval_episode(str(run), episode, driver, path)
        robots = np.stack([s[0] for s in steps])
        target = np.stack([s[2] for s in steps])
        assert robots.shape == ref["robots"].shape, f"episode {episode}: {robots.shape} steps vs {ref['robots'].shape}"
        assert np.array_equal(robots, ref["robots"]) and np.array_equal(target, ref["target"]), f"{driver} episode {episode}: positions differ"
        for f in ("e_rho", "e_phi", "e_omega"):
            assert np.array_equal(m["final"][f], ref[f"final_abs_{f}"]), f"{driver} episode {episode}: final |{f}| differs"
        assert np.array_equal(m["collisions"], ref["collisions"])
        assert np.array_equal(m["reward"], ref["cumulative_reward"]), "cumulative rewards, summed in the same order"
        assert m["enclosed"] == ref["enclosed"] and m["steps"] == ref["steps"]


@pytest.mark.parametrize("name,path", CASES)
def test_python_episodes_write_the_cli_csv_files_byte_for_byte(tiny_runs, name, path):
    run = tiny_runs[name]
    label = path or "train"
    rows = []
    for episode in range(3):
        env, steps, times, _ = drive(run, episode, "learned", path)
        rows += trajectory_rows(env, episode, steps, times)
    want = (run / f"trajectory_{label}.csv").read_text()
    assert csv_text(["episode", "step", "time", "body", "x", "y", "radius"], rows) == want
    # The per-robot rows of eval: every column Python sees through infos.
    have, theirs = [], []
    with open(run / f"eval_{label}_robots.csv") as f:
        for r in csv.DictReader(f):
            theirs.append([r["controller"], r["episode"], r["robot"], r["final_abs_e_rho"], r["final_abs_e_phi"], r["final_abs_e_omega"], r["mean_abs_e_rho"], r["collisions"]])
    for driver in ["learned", "baseline", "do_nothing"]:
        for episode in range(4):
            _, _, _, m = drive(run, episode, driver, path)
            for i in range(len(m["collisions"])):
                fin = m["final"]
                have.append([driver, str(episode), str(i), f6(fin["e_rho"][i]), f6(fin["e_phi"][i]), f6(fin["e_omega"][i]), f6(m["mean_abs_e_rho"][i]), str(m["collisions"][i])])
    assert have == theirs


@pytest.mark.parametrize("name,path", CASES)
def test_evaluate_scores_a_python_policy_by_the_eval_protocol(tiny_runs, name, path, tmp_path):
    # The run's own actors, called from Python: every file `encircle eval`
    # wrote, byte for byte.
    run = tiny_runs[name]
    label = path or "train"
    policy = encircle.load_policy(run)
    calls = [0]

    def python_policy(obs):
        calls[0] += 1
        return policy(obs)

    out = tmp_path / "python-eval"
    rows = encircle.evaluate(python_policy, run, out, path=path)
    assert [r["controller"] for r in rows] == ["learned", "baseline", "do_nothing"] and calls[0] > 0
    files = [f"eval_{label}.csv", f"eval_{label}.md", f"eval_{label}_episodes.csv", f"eval_{label}_robots.csv", f"eval_{label}_contacts.csv", f"trajectory_{label}.csv"]
    for f in files:
        assert (out / f).read_bytes() == (run / f).read_bytes(), f
    assert (out / "spec.ron").read_bytes() == (run / "spec.ron").read_bytes()


def test_evaluate_raises_the_policy_s_own_exception_and_writes_nothing(tiny_runs, tmp_path):
    run = tiny_runs["sim2_moving.ron"]

    class Boom(Exception):
        pass

    def failing(obs):
        raise Boom("policy broke")

    with pytest.raises(Boom, match="policy broke"):
        encircle.evaluate(failing, run, tmp_path / "a")
    assert not any(p.name.startswith("eval_") for p in (tmp_path / "a").iterdir())
    with pytest.raises(ValueError, match="returned no action for 'robot_0'"):
        encircle.evaluate(lambda obs: {}, run, tmp_path / "b")
    with pytest.raises(ValueError, match="action of 'robot_1': expected shape"):
        encircle.evaluate(lambda obs: {a: [0.0, 0.0, 0.0] if a == "robot_1" else [0.0, 0.0] for a in obs}, run, tmp_path / "c")
    other = tmp_path / "d"
    encircle.evaluate(encircle.load_policy(run), run, other, episodes=1)
    with pytest.raises(FileExistsError, match="holds another spec"):
        encircle.evaluate(encircle.load_policy(run), run, other, episodes=1, overrides=["seed=99"])


@pytest.mark.parametrize("agent,others", [("robot_1", "baseline"), ("robot_0", "do_nothing"), ("target", "baseline")])
def test_evaluate_scores_a_single_agent_policy_as_the_single_agent_view_plays_it(agent, others, tmp_path):
    # `agent=`: the policy drives one agent on its observation array, the
    # baseline (or nothing) the other robots: the learned rows' trajectory
    # is the one SingleAgentEnv gives on the same evaluation episodes.
    name = "sim3_escaping" if agent == "target" else "sim2_moving"
    over = ["eval.steps=Some(30)"]

    def policy(obs):
        return np.clip(obs[:2] * 4.0, -1, 1).astype(np.float32)

    rows = encircle.evaluate(policy, name, tmp_path, episodes=3, overrides=over, agent=agent, others=others)
    assert [r["controller"] for r in rows] == ["learned", "baseline", "do_nothing"]
    view = encircle.SingleAgentEnv(name, agent=agent, others=others, overrides=over)
    env = view.parallel_env
    want = []
    for episode in range(3):
        obs, info = view.reset(options={"eval_episode": episode})
        steps, times = [env.raw.state()], [info["time"]]
        done = False
        while not done:
            obs, _, term, trunc, info = view.step(policy(obs))
            steps.append(env.raw.state())
            times.append(info["time"])
            done = term or trunc
        want += trajectory_rows(env, episode, steps, times)
    assert (tmp_path / "trajectory_train.csv").read_text() == csv_text(["episode", "step", "time", "body", "x", "y", "radius"], want)
    with pytest.raises(ValueError, match=r'agent: "robot_9" is not one of'):
        encircle.evaluate(policy, name, tmp_path / "x", episodes=1, agent="robot_9")
    with pytest.raises(ValueError, match=r"others: expected \"baseline\" or \"do_nothing\""):
        encircle.evaluate(policy, name, tmp_path / "y", episodes=1, agent=agent, others="nobody")
