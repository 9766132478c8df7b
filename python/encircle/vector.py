"""Many copies of one task stepped in one call on numpy arrays.

Sub-environment ``i`` is a lone ``parallel_env(spec, seed=seed + i)`` playing
its training episodes one after another, bit for bit; an episode that ends
resets at once (same-step auto-reset: the returned observation is the new
episode's first, ``infos["final_obs"]`` the old one's last)."""

from __future__ import annotations

import os

import numpy as np

from . import _encircle
from .parallel import check_seed


class VectorEnv:
    """``num_envs`` copies of the task of ``spec`` (see the module doc).

    ``reset(seed=None)`` returns ``(obs, infos)``; ``step(actions)`` with
    float32 ``actions`` of shape ``(num_envs, agents, 2)`` returns ``(obs,
    rewards, terminated, truncated, infos)``: ``obs`` float32 ``(num_envs,
    robots, obs_dim)``, ``rewards`` float64 ``(num_envs, agents)``,
    ``terminated``/``truncated`` bool ``(num_envs,)``. With a learned target
    (Sim III) its observations are ``infos["target_obs"]``, ``(num_envs,
    target_obs_dim)``, and its action is row ``robots`` of ``actions``.
    ``threads`` steps blocks of at least 256 sub-environments in parallel
    (fewer are not worth a thread; the bits do not depend on it). A vector
    environment pickles and deep-copies at any point, every sub-environment
    going on bit for bit."""

    def __init__(self, spec, num_envs, seed=None, overrides=(), path=None, threads=1):
        seed = check_seed(seed)
        self._raw = _encircle.RawVectorEnv(os.fspath(spec), int(num_envs), list(overrides), path, seed, int(threads))
        self.num_envs = self._raw.num_envs
        self.robots = self._raw.robots
        n = self.robots
        self.agents = [f"robot_{i}" for i in range(n)] + (["target"] if self._raw.agents > n else [])
        self.obs_dims = self._raw.obs_dims

    @property
    def seeds(self):
        return self._raw.seeds

    def reset(self, seed=None):
        robots, target = self._raw.reset(check_seed(seed))
        infos = {} if target is None else {"target_obs": target}
        return robots, infos

    def step(self, actions):
        a = np.asarray(actions)
        shape = (self.num_envs, len(self.agents), 2)
        if a.dtype.kind not in "fiu":
            raise TypeError(f"actions: expected real numbers (float32, or any integer or float dtype, converted), got dtype {a.dtype}")
        if a.shape != shape:
            raise ValueError(f"actions: expected shape {shape} (num_envs, agents, 2), got {a.shape}")
        a = np.ascontiguousarray(a, dtype=np.float32)
        robots, target, rewards, terminated, truncated, final_robots, final_target = self._raw.step(a)
        infos = {"final_obs": final_robots}
        if target is not None:
            infos["target_obs"] = target
            infos["final_target_obs"] = final_target
        return robots, rewards, terminated, truncated, infos


def vector_env(spec, num_envs, seed=None, overrides=(), path=None, threads=1) -> VectorEnv:
    """``num_envs`` copies of the task of ``spec`` (see :class:`VectorEnv`)."""
    return VectorEnv(spec, num_envs, seed=seed, overrides=overrides, path=path, threads=threads)
