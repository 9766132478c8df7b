"""Any Python policy scored by the protocol of ``encircle eval``."""

from __future__ import annotations

import os

from . import _encircle


def evaluate(policy, spec_or_run, out, episodes=None, path=None, overrides=()):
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
    raised as it was, and leaves no evaluation files."""
    return _encircle.evaluate(policy, os.fspath(spec_or_run), os.fspath(out), episodes, path, list(overrides))
