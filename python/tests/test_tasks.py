"""Packaged tasks: the specs of reproductions/ are built into the package,
named with or without their version, from any directory; a path still
works; each single-agent view is a registered Gymnasium id."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import warnings

import gymnasium
import pytest

import encircle
from conftest import ROOT, SPECS

NAMES = ["sim1_no_priority", "sim1_priority", "sim2_moving", "sim3_escaping"]
ALL = NAMES + [f"{n}_feasible" for n in NAMES]


def spec_files():
    """Every spec file of reproductions/ and reproductions/feasible/ (files
    that are not specs, such as claims.ron, do not load as a task)."""
    out = {}
    for f in sorted([*SPECS.glob("*.ron"), *(SPECS / "feasible").glob("*.ron")]):
        try:
            encircle.parallel_env(f)
        except ValueError:
            continue
        out[f.stem] = f
    return out


def test_tasks_lists_every_spec_of_reproductions_one_line_each():
    tasks = encircle.tasks()
    assert list(tasks) == [f"{n}_v0" for n in ALL]
    files = spec_files()
    assert sorted(files) == sorted(ALL), "a spec added to reproductions/ is added to python/src/tasks.rs"
    for name, f in files.items():
        assert encircle.task_text(name) == f.read_text(), f"{name}: the packaged text is the file's"
    lines = str(tasks).splitlines()
    assert len(lines) == len(ALL)
    assert lines[1].startswith("sim1_priority_v0: Simulation I, second experiment") and lines[1].endswith(".")
    assert all("\n" not in s and 10 < len(s) <= 200 for s in tasks.values())


@pytest.mark.parametrize("name", ALL)
def test_a_packaged_task_is_its_spec_file(name):
    f = spec_files()[name]
    for spec in (name, f"{name}_v0"):
        by_path = encircle.parallel_env(f, seed=3)
        env = encircle.parallel_env(spec, seed=3)
        assert env.spec_ron() == by_path.spec_ron()
        assert env.reset()[0]["robot_0"].tobytes() == by_path.reset()[0]["robot_0"].tobytes()


def test_unknown_names_and_versions_are_refused_by_name():
    with pytest.raises(FileNotFoundError, match=r"sim9: no such spec file, nor a packaged task \(encircle.tasks\(\) lists them\)"):
        encircle.parallel_env("sim9")
    with pytest.raises(ValueError, match=r"sim1_priority_v1: no such version of sim1_priority; its versions are \[sim1_priority_v0\]"):
        encircle.parallel_env("sim1_priority_v1")
    with pytest.raises(KeyError, match="no packaged task"):
        encircle.task_text("sim9")


def test_gymnasium_ids_build_the_single_agent_views():
    for name in ALL:
        gid = encircle.gymnasium_id(f"{name}_v0")
        assert gid in gymnasium.registry, gid
    assert encircle.gymnasium_id("sim1_no_priority_feasible_v0") == "encircle/Sim1NoPriorityFeasible-v0"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gymnasium.make("encircle/Sim1Priority-v0", seed=2)
        gymnasium.utils.env_checker.check_env(env.unwrapped, skip_render_check=True)
        obs, info = env.reset(seed=1)
        assert env.observation_space.contains(obs)
        target = gymnasium.make("encircle/Sim3Escaping-v0", agent="target")
        assert target.reset(seed=1)[0].shape == encircle.parallel_env("sim3_escaping").observation_space("target").shape


def test_tasks_work_from_a_directory_outside_the_checkout(tmp_path):
    # A fresh interpreter in an empty directory: nothing resolves against
    # the checkout.
    script = textwrap.dedent(f"""
        import os, gymnasium, numpy as np, encircle
        assert not os.path.exists("reproductions")
        for name in {ALL!r}:
            env = encircle.parallel_env(name + "_v0")
            env.reset(seed=1)
            env.step({{a: np.zeros(2, np.float32) for a in env.agents}})
        vec = encircle.vector_env("sim3_escaping", 2, seed=1)
        vec.reset()
        single = encircle.SingleAgentEnv("sim2_moving_v0", path="circle")
        single.reset(seed=1)
        gymnasium.make("encircle/Sim2MovingFeasible-v0").reset(seed=1)
        assert encircle.parallel_env({str(SPECS / "sim1_priority.ron")!r}).spec_ron() == encircle.parallel_env("sim1_priority").spec_ron()
        print(len(encircle.tasks()))
    """)
    out = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == str(len(ALL))
    assert not str(tmp_path).startswith(str(ROOT))
