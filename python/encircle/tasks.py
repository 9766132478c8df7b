"""The packaged tasks: every spec of the repository's ``reproductions/`` and
``reproductions/feasible/``, built into the package, so that a task is
named rather than found on disk (``parallel_env("sim1_priority")`` from any
directory). A name takes a version, ``sim1_priority_v0``; every task is at
version 0, and a change to what a packaged task computes would be a new
version. Each task's single-agent view (:class:`encircle.SingleAgentEnv`)
is registered with Gymnasium on import as ``encircle/<Name>-v0``, e.g.
``gymnasium.make("encircle/Sim1Priority-v0")``."""

from __future__ import annotations

import re

import gymnasium

from . import _encircle


class TaskList(dict):
    """``{versioned name: one-line summary}``, shown one line a task."""

    def __repr__(self):
        return "\n".join(f"{name}: {summary}" for name, summary in self.items())

    __str__ = __repr__


# Past this length a summary stops at its first comma (outside brackets)
# after SHORT characters.
LONG, SHORT = 150, 60


def _summary(text):
    """The first sentence of a spec's leading comment (a full stop before
    a capital, or after a digit or a bracket: "Fig. 7" goes on), cut at a
    comma when long."""
    lines = []
    for line in text.splitlines():
        if not line.startswith("//"):
            break
        lines.append(line[2:].strip())
    words = " ".join(lines)
    m = re.match(r"(.*?(?:\.(?=\s+[A-Z])|(?<=[0-9)])\.(?=\s)|\.$))", words)
    sentence = m.group(1) if m else words
    if len(sentence) > LONG:
        depth = 0
        for i, c in enumerate(sentence):
            depth += (c == "(") - (c == ")")
            if c == "," and depth == 0 and i >= SHORT:
                return sentence[:i] + "."
    return sentence


def _files():
    return {name: (file, text) for name, file, text in _encircle.packaged_tasks()}


def tasks() -> TaskList:
    """The packaged tasks, ``{versioned name: one-line summary}`` (printed,
    one line a task). Any of the names, with or without its ``_v0``, is a
    ``spec`` for :func:`encircle.parallel_env` and the other constructors."""
    return TaskList((name, _summary(text)) for name, (_, text) in _files().items())


def task_text(name) -> str:
    """The spec text of packaged task ``name`` (as in ``reproductions/``)."""
    files = _files()
    key = name if name in files else f"{name}_v0"
    if key not in files:
        raise KeyError(f"{name!r}: no packaged task of that name; the tasks are {list(files)}")
    return files[key][1]


def gymnasium_id(name) -> str:
    """``sim1_priority_v0`` -> ``encircle/Sim1Priority-v0``."""
    base, version = re.fullmatch(r"(.*)_v(\d+)", name).groups()
    return "encircle/" + "".join(w[:1].upper() + w[1:] for w in base.split("_")) + f"-v{version}"


def register_gymnasium():
    """Registers every packaged task's single-agent view (once)."""
    for name in _files():
        gid = gymnasium_id(name)
        if gid not in gymnasium.registry:
            gymnasium.register(id=gid, entry_point="encircle.single:SingleAgentEnv", kwargs={"spec": name})
