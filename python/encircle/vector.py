"""Many copies of one task stepped in one call on numpy arrays, as a
Gymnasium ``VectorEnv``.

Sub-environment ``i`` is a lone ``parallel_env(spec, seed=seed + i)`` playing
its training episodes one after another, bit for bit; an episode that ends
resets at once (same-step auto-reset, ``metadata["autoreset_mode"]`` is
``AutoresetMode.SAME_STEP``: the returned observation is the new episode's
first, ``infos["final_obs"]`` the old one's last where ``infos["_final_obs"]``
is set)."""

from __future__ import annotations

import os

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from . import _encircle
from .parallel import check_seed


class VectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` copies of the task of ``spec`` (see the module doc), in
    the conventions of ``gymnasium.vector.VectorEnv``: ``single_observation_space``
    is a sub-environment's robot observations, float32 ``(robots, obs_dim)``
    with the bounds of ``parallel_env``'s observation spaces;
    ``single_action_space`` its actions, float32 ``Box(-1, 1, (agents, 2))``
    (robots, then a learned target); ``observation_space`` and
    ``action_space`` are those batched, ``(num_envs, ...)``.

    ``reset(seed=None)`` returns ``(obs, infos)``; ``step(actions)`` with
    ``actions`` of shape ``(num_envs, agents, 2)`` (any real dtype, converted
    to float32) returns ``(obs, rewards, terminated, truncated, infos)``:
    ``obs`` float32 ``(num_envs, robots, obs_dim)``, ``rewards`` float64
    ``(num_envs, agents)``, one per agent (the task has several: Gymnasium's
    single-agent vector environments have ``(num_envs,)``),
    ``terminated``/``truncated`` bool ``(num_envs,)``. ``infos["final_obs"]``
    holds every sub-environment's observation before any reset and
    ``infos["_final_obs"]`` marks the ones that ended. With a learned target
    (Sim III) its observations are ``infos["target_obs"]``, ``(num_envs,
    target_obs_dim)`` in ``target_observation_space``, and its action is row
    ``robots`` of ``actions``.
    ``threads`` shares a step's sub-environments out in chunks between the
    calling thread and ``threads - 1`` helper threads started once (at
    least 256 sub-environments a thread: fewer are not worth one; the bits
    do not depend on it). An action that is not finite is refused before
    any sub-environment moves. A vector
    environment pickles and deep-copies at any point, every sub-environment
    going on bit for bit."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, spec, num_envs, seed=None, overrides=(), path=None, threads=1):
        seed = check_seed(seed)
        spec = os.fspath(spec)
        self._raw = _encircle.RawVectorEnv(spec, int(num_envs), list(overrides), path, seed, int(threads))
        self.num_envs = self._raw.num_envs
        self.robots = self._raw.robots
        n = self.robots
        self.agents = [f"robot_{i}" for i in range(n)] + (["target"] if self._raw.agents > n else [])
        self.obs_dims = self._raw.obs_dims
        # The bounds of the task's observation spaces (those of one lone
        # environment of the same task).
        bounds = [np.asarray(b, np.float32) for b in _encircle.RawEnv(spec, list(overrides), path, seed).obs_bounds()]
        robot = np.tile(bounds[0], (n, 1))
        self.single_observation_space = spaces.Box(-robot, robot, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (len(self.agents), 2), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._action_shape = self.action_space.shape
        self.single_target_observation_space = None
        self.target_observation_space = None
        if len(self.agents) > n:
            self.single_target_observation_space = spaces.Box(-bounds[n], bounds[n], dtype=np.float32)
            self.target_observation_space = batch_space(self.single_target_observation_space, self.num_envs)

    @property
    def seeds(self):
        return self._raw.seeds

    def reset(self, seed=None, options=None):
        """Resets every sub-environment: ``seed`` restarts sub-environment
        ``i`` from ``seed + i`` (a list of seeds must be that: ``[seed, seed +
        1, ...]``). No option is known, so any option key is refused."""
        if isinstance(seed, (list, tuple, np.ndarray)):
            seeds = [check_seed(s) for s in seed]
            if len(seeds) != self.num_envs or any(s is None or s != (seeds[0] + i) % 2**64 for i, s in enumerate(seeds)):
                raise ValueError(f"seed: sub-environment i is seeded seed + i; give one int or [seed, seed + 1, ..., seed + {self.num_envs - 1}], got {list(seed)!r}")
            seed = seeds[0]
        seed = check_seed(seed)
        if options:
            raise ValueError(f"options: unknown keys {list(options)}; a vector environment takes none")
        super().reset(seed=seed)
        robots, target = self._raw.reset(seed)
        infos = {} if target is None else {"target_obs": target}
        return robots, infos

    def step(self, actions):
        a = actions
        # The common case, a C-ordered float32 array of the right shape,
        # goes straight through: this wrapper's cost is per call.
        if not (type(a) is np.ndarray and a.dtype is _F32 and a.shape == self._action_shape and a.flags.c_contiguous):
            a = self._actions(actions)
        robots, target, rewards, terminated, truncated, final_robots, final_target, ended = self._raw.step(a)
        infos = {"final_obs": final_robots, "_final_obs": ended}
        if target is not None:
            infos["target_obs"] = target
            infos["final_target_obs"] = final_target
            infos["_final_target_obs"] = ended
        return robots, rewards, terminated, truncated, infos

    def _actions(self, actions):
        """`actions` as a C-ordered float32 array, or a clear error."""
        a = np.asarray(actions)
        if a.dtype.kind not in "fiu":
            raise TypeError(f"actions: expected real numbers (float32, or any integer or float dtype, converted), got dtype {a.dtype}")
        if a.shape != self._action_shape:
            raise ValueError(f"actions: expected shape {self._action_shape} (num_envs, agents, 2), got {a.shape}")
        return np.ascontiguousarray(a, dtype=np.float32)


_F32 = np.dtype(np.float32)


def vector_env(spec, num_envs, seed=None, overrides=(), path=None, threads=1) -> VectorEnv:
    """``num_envs`` copies of the task of ``spec`` (see :class:`VectorEnv`)."""
    return VectorEnv(spec, num_envs, seed=seed, overrides=overrides, path=path, threads=threads)
