"""A study with cells trained outside encircle: the Python side writes them
with ``encircle.evaluate_cell`` and ``encircle report`` decides claims on
them beside cells the command line trained (the worked example's pipeline,
at smoke scale)."""

from __future__ import annotations

import csv
import subprocess

import numpy as np
import pytest

import encircle
from conftest import ROOT, binary, cli

STUDY = """(
    name: "outside",
    specs: ["{spec}"],
    seeds: [1, 2],
    set: ["episode.steps=20", "learner.batch_size=16", "learner.buffer_capacity=400", "eval.steps=Some(20)"],
    variants: [
        (name: "base"),
        (name: "python", trained_by: Some("a Python learner"), set: ["episode.episodes=7"]),
    ],
    scale: Some((episodes: Some(20), warmup: Some(32), noise_decay_steps: Some(200))),
    eval: (episodes: Some(3)),
)
"""

CLAIMS = """(
    study: "study.ron",
    title: "Smoke: a policy from Python",
    readings: "*python*: zero actions from Python.",
    bootstrap: (seed: 1, resamples: 200, confidence_pct: 95.0),
    block: 5,
    claims: [(
        id: "P1", title: "t", quote: "q",
        tests: [
            (id: "P1.1", statement: "e_rho", why: "w",
             measure: {measure},
             decide: Lower,
             rows: [
                (reading: "python vs base", group: "sim1_priority-python", against: Some(Group("sim1_priority-base"))),
                (reading: "python vs baseline", group: "sim1_priority-python", against: Some(Controller("baseline"))),
             ]),
        ],
    )],
)
"""

EVAL_MEASURE = 'Eval(labels: ["train"], controller: "learned", column: "final_abs_e_rho", per: TerminateRho, reduce: Mean)'
TRAINING_MEASURE = 'Training(column: "final_abs_e_rho", from: 0.9, to: 1.0, per: TerminateRho)'


def zero_policy(obs):
    return {a: np.zeros(2, dtype=np.float32) for a in obs}


@pytest.fixture
def study(tmp_path):
    path = tmp_path / "study.ron"
    path.write_text(STUDY.format(spec=ROOT / "reproductions" / "sim1_priority.ron"))
    return path


def run(*args):
    return subprocess.run([str(binary()), *map(str, args)], capture_output=True, text=True)


def test_study_cells_name_the_cells_and_their_overrides(study):
    cells = encircle.study_cells(study)
    assert [c["name"] for c in cells] == ["sim1_priority-base-s1", "sim1_priority-base-s2", "sim1_priority-python-s1", "sim1_priority-python-s2"]
    assert [c["trained_by"] for c in cells] == [None, None, "a Python learner", "a Python learner"]
    py = cells[2]
    assert py["group"] == "sim1_priority-python" and py["seed"] == 1 and py["eval_paths"] == ["train"] and py["eval_episodes"] == 3
    assert py["overrides"][0] == "seed=1" and py["overrides"][-1] == "episode.episodes=7"
    # The overrides resolve the spec file to the cell's spec: the task a
    # learner trains on is the cell's.
    env = encircle.parallel_env(py["spec_file"], overrides=py["overrides"])
    assert env.max_steps == 20
    listed = cli("study", study, "--list")
    assert "trained by a Python learner" in listed


def test_evaluate_cell_writes_the_study_layout_and_the_report_decides_on_it(study, tmp_path):
    out = tmp_path / "out"
    cli("study", study, "--out", out, "--jobs", "1", "--allow-dirty")
    for cell in encircle.study_cells(study):
        if cell["trained_by"]:
            # `encircle study` refuses to train it, naming the way to write it.
            r = run("study", study, "--out", out, "--cell", cell["index"], "--allow-dirty")
            assert r.returncode == 2 and "trained outside encircle" in r.stderr and "evaluate_cell" in r.stderr, r.stderr
            rows = encircle.evaluate_cell(zero_policy, study, cell, out)
            assert [(r["path"], r["controller"]) for r in rows] == [("train", "learned"), ("train", "baseline"), ("train", "do_nothing")]
            assert encircle.evaluate_cell(zero_policy, study, cell, out) == [], "an evaluated cell is not evaluated again"
            # Now finished: `study --cell` skips it.
            assert run("study", study, "--out", out, "--cell", cell["index"], "--allow-dirty").returncode == 0
    with pytest.raises(ValueError, match="trained by encircle"):
        encircle.evaluate_cell(zero_policy, study, 0, out)
    claims = tmp_path / "claims.ron"
    claims.write_text(CLAIMS.format(measure=EVAL_MEASURE))
    report = tmp_path / "report"
    cli("report", out, "--claims", claims, "--study", study, "--out", report)
    text = (report / "REPORT.md").read_text()
    assert text.startswith("# Smoke: a policy from Python\n")
    assert "4 of 4 cells have run" in text and "**Readings.** *python*: zero actions from Python." in text
    rows = [r for r in csv.DictReader((report / "verdicts.csv").open()) if r["group"] == "sim1_priority-python" and r["seeds_used"] == "all"]
    assert [r["reading"] for r in rows] == ["python vs base", "python vs baseline"], rows
    # Two seeds are fewer than the report decides on (the claims file's
    # min_seeds, 5): the rows are measured, and read "too few seeds".
    assert all(r["seeds"] == "2" and r["verdict"] == "too few seeds" and r["p_exact"] != "" for r in rows), rows
    assert not (report / "curves_sim1_priority-python.png").exists(), "no training curves of a cell trained elsewhere"
    assert (report / "curves_sim1_priority-base.png").is_file()
    # The report regenerates from its own cells, the Python ones included.
    again = tmp_path / "again"
    cli("report", report, "--claims", claims, "--study", study, "--out", again)
    assert (again / "REPORT.md").read_bytes() == (report / "REPORT.md").read_bytes()
    # An edited evaluation file of a Python cell is refused by its digest.
    edited = report / "cells" / "sim1_priority-python-s1" / "eval_train_episodes.csv"
    edited.write_text(edited.read_text().replace("learned,0,", "learned,0,9", 1))
    r = run("report", report, "--claims", claims, "--study", study, "--out", tmp_path / "third")
    assert r.returncode == 1 and "sim1_priority-python-s1" in r.stderr and "sha256" in r.stderr, r.stderr


def test_a_training_measure_on_cells_trained_elsewhere_is_refused_at_load(study, tmp_path):
    claims = tmp_path / "claims.ron"
    claims.write_text(CLAIMS.format(measure=TRAINING_MEASURE))
    (tmp_path / "empty").mkdir()
    r = run("report", tmp_path / "empty", "--claims", claims, "--study", study, "--out", tmp_path / "report")
    assert r.returncode == 2, r.stderr
    assert "claims[0].tests[0].rows[0].group" in r.stderr and "trained outside encircle" in r.stderr, r.stderr
    assert not (tmp_path / "report" / "REPORT.md").exists()
