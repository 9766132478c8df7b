"""Shared fixtures: the repository, the `encircle` binary the Makefile built,
and small runs trained and evaluated by that binary (the command line is the
reference every Python-driven episode is held against)."""

from __future__ import annotations

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
SPECS = ROOT / "reproductions"
ALL_SPECS = ["sim1_no_priority.ron", "sim1_priority.ron", "sim2_moving.ron", "sim3_escaping.ron"]


def binary() -> pathlib.Path:
    b = pathlib.Path(os.environ.get("ENCIRCLE_BIN", ROOT / "target" / "release" / "encircle"))
    if not b.is_file():
        pytest.fail(f"{b}: no encircle binary; build it with `cargo build --release` or set ENCIRCLE_BIN")
    return b


def cli(*args):
    out = subprocess.run([str(binary()), *map(str, args)], capture_output=True, text=True)
    assert out.returncode == 0, f"encircle {' '.join(map(str, args))} failed:\n{out.stderr}"
    return out.stdout


# A few training episodes with updates (warm-up below the steps taken), and
# short evaluations: every code path of a full run, in seconds.
TINY = {
    "sim2_moving.ron": ["--set", "episode.episodes=3", "--set", "episode.steps=40", "--set", "learner.warmup=Some(64)", "--set", "learner.batch_size=32", "--set", "eval.episodes=4", "--set", "eval.steps=Some(50)"],
    "sim3_escaping.ron": ["--set", "episode.episodes=3", "--set", "episode.steps=40", "--set", "learner.warmup=Some(64)", "--set", "learner.batch_size=32", "--set", "eval.episodes=4", "--set", "eval.steps=Some(50)", "--set", "episode.policy_snapshot_every=0"],
}


@pytest.fixture(scope="session")
def tiny_runs(tmp_path_factory):
    """{spec name: run directory}, trained and evaluated by the CLI (Sim II
    also on its figure-eight path)."""
    runs = {}
    for name, flags in TINY.items():
        run = tmp_path_factory.mktemp(name.removesuffix(".ron")) / "run"
        cli("train", SPECS / name, "--out", run, *flags)
        cli("eval", run)
        if name == "sim2_moving.ron":
            cli("eval", run, "--path", "figure_eight")
        runs[name] = run
    return runs
