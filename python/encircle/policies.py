"""Policies that drive an :class:`~encircle.parallel.EncircleParallelEnv`:
a trained run's actors and the classical baseline, the two that ``encircle
eval`` scores beside each other."""

from __future__ import annotations

import os

import numpy as np

from . import _encircle


class TrainedPolicy:
    """The deterministic actors of a run directory (``RUN/spec.ron`` and
    ``RUN/policies/``). ``policy(observations)`` maps ``{agent: obs}`` to
    ``{agent: action}`` for every agent it is given; the actions are the
    exact float32 values ``encircle eval`` feeds the environment."""

    def __init__(self, run):
        self.run = os.fspath(run)
        self._raw = _encircle.Policy(self.run)
        n = self._raw.robots
        self.agents = [f"robot_{i}" for i in range(n)] + (["target"] if self._raw.agents > n else [])
        self._index = {a: i for i, a in enumerate(self.agents)}

    def act(self, agent, obs):
        if agent not in self._index:
            raise KeyError(f"unknown agent {agent!r}; this run's learners are {self.agents}")
        return self._raw.act(self._index[agent], np.ascontiguousarray(obs, dtype=np.float32))

    def __call__(self, observations):
        return {a: self.act(a, o) for a, o in observations.items()}


def load_policy(run) -> TrainedPolicy:
    """The trained policies of ``run`` (see :class:`TrainedPolicy`)."""
    return TrainedPolicy(run)


class BaselinePolicy:
    """The classical controller of ``encircle eval`` bound to one
    environment (it reads the full state, not the observations).

    ``accelerations()`` gives its exact commands (float64, m/s^2) for
    ``env.step(actions, accelerations=...)``: stepped that way an episode is
    bit for bit the baseline episode of ``encircle eval``. ``policy(obs)``
    gives the same commands as float32 robot actions (divided by
    ``max_accel``, clipped to the unit disc), for code that only speaks
    actions; those lose the last bits."""

    def __init__(self, env):
        self.env = env.unwrapped if hasattr(env, "unwrapped") else env
        raw = self.env.raw
        self._robots = raw.robots
        self._max_accel = _max_accel(raw)

    def accelerations(self):
        return self.env.raw.baseline_accelerations()

    def __call__(self, observations=None):
        acc = self.accelerations() / self._max_accel
        norm = np.linalg.norm(acc, axis=1, keepdims=True)
        acc = np.where(norm > 1.0, acc / np.maximum(norm, 1e-300), acc)
        return {f"robot_{i}": acc[i].astype(np.float32) for i in range(self._robots)}


def _max_accel(raw):
    # One unit action along x is exactly max_accel along x.
    return float(raw.accel(0, [1.0, 0.0])[0])


def baseline_policy(env) -> BaselinePolicy:
    """The classical baseline for ``env`` (see :class:`BaselinePolicy`)."""
    return BaselinePolicy(env)
