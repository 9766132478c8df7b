"""Any Python policy scored by the protocol of ``encircle eval``."""

from __future__ import annotations

import os

from . import _encircle


def evaluate(policy, spec_or_run, out, episodes=None, path=None, overrides=(), agent=None, others="baseline"):
    """Runs ``policy`` (a callable ``{agent: obs} -> {agent: action}``) on the
    seeded evaluation episodes of ``spec_or_run`` (a spec file, or a run
    directory whose learners then drive a learned target, as in ``encircle
    eval``), beside the classical baseline and the do-nothing controller on
    the same episodes, and writes the files ``encircle eval`` writes
    (``eval_<path>.csv``/``.md``, the per-episode, per-robot and contacts
    CSVs, ``trajectory_<path>.csv``; the policy's episodes are the
    ``learned`` rows) into the directory ``out``, with its resolved
    ``spec.ron`` and a ``manifest.json``. ``episodes`` defaults to the
    spec's ``eval.episodes``, ``path`` to the training motion. Returns each
    controller's aggregate row as a dict. An exception in ``policy`` is
    raised as it was, and leaves no evaluation files.

    ``agent`` (e.g. ``"robot_0"``) scores a single-agent policy, as
    :class:`encircle.SingleAgentEnv` trains one: ``policy(obs) -> action``
    on that agent's observation array drives it alone, and ``others``
    (``"baseline"`` or ``"do_nothing"``) drives every other robot; a learned
    target that is not the agent follows a run's learners, else stands
    still."""
    return _encircle.evaluate(policy, os.fspath(spec_or_run), os.fspath(out), episodes, path, list(overrides), agent, others)


def study_cells(study, paper_scale=False):
    """The cells of the study file ``study`` (as ``encircle study --list``
    numbers them), each a dict with ``index``, ``name``, ``group``,
    ``variant``, ``seed``, ``spec_file``, ``overrides``, ``trained_by``,
    ``eval_paths`` and ``eval_episodes``. ``parallel_env(cell["spec_file"],
    overrides=cell["overrides"])`` is the cell's task, spec for spec; the
    cells whose ``trained_by`` is set are the ones a learner outside
    encircle trains and ``evaluate_cell`` scores."""
    return _encircle.study_cells(os.fspath(study), paper_scale)


def evaluate_cell(policy, study, cell, out, paper_scale=False):
    """Scores ``policy`` (as in ``evaluate``) on every evaluation cell
    ``cell`` (its index, or a dict from ``study_cells``) of the study file
    ``study`` carries, with the study's episodes, into ``out/cells/<name>/``:
    the layout ``encircle study --out out`` writes, so that ``encircle report
    out --claims FILE`` compares this policy with encircle's learners and
    the baseline. Only a cell of a variant with ``trained_by`` is taken;
    evaluations its manifest already records are skipped. Returns the
    aggregate rows written, each with its ``path``."""
    index = cell["index"] if isinstance(cell, dict) else cell
    return _encircle.evaluate_cell(policy, os.fspath(study), int(index), os.fspath(out), paper_scale)
