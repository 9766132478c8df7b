"""The encirclement task as a PettingZoo ``ParallelEnv``.

Agents are ``robot_0 .. robot_{n-1}``, plus ``target`` when the target learns
(Sim III, ``target_motion: Learned``). Every agent's action is a float32
``Box(-1, 1, (2,))``: a world-frame acceleration, clipped to the unit disc
and scaled by the body's ``max_accel``. Observations are float32 ``Box``es
with finite per-entry bounds (from the arena, the top speeds and the error
clip; ``RawEnv.obs_bounds``): a robot sees ``19 + 3 m`` values (target, its two angular neighbours, its
own formation errors, the ``m`` obstacles nearest first), the learned target
``4 + 4 n + 3 m``; see ``OBSERVATION_LAYOUT``. Positions are scaled by half
the arena side, velocities by the robot's top speed.

``state()`` is the global state a centralised critic needs (float32, inside
``state_space``): every body's position and velocity, the obstacles, the
episode's progress and the target's motion phase; see ``STATE_LAYOUT``.

Environments pickle and ``copy.deepcopy`` at any point: a copy goes on bit
for bit as the original (the world, the seeded streams, the episode).

Rewards are the paper's: eq. 20 per robot (plus eq. 22 in Sim III), eq. 16 +
eq. 21 for the target. An episode *terminates* for every agent when the
formation is complete (if the spec enables early termination) and is
*truncated* at the step limit; then ``agents`` is empty until ``reset``.
"""

from __future__ import annotations

import os

import numpy as np
from gymnasium import logger, spaces
from pettingzoo import ParallelEnv

from . import _encircle

OBSERVATION_LAYOUT = {
    "robot": [
        ("0-1", "target position - own position / (arena / 2)"),
        ("2-3", "target velocity - own velocity / robot max speed"),
        ("4-5", "own velocity / robot max speed"),
        ("6-7", "own position / (arena / 2)"),
        ("8-11", "clockwise neighbour: relative position, relative velocity"),
        ("12-15", "counter-clockwise neighbour: relative position, relative velocity"),
        ("16-18", "e_rho / rho*, e_phi / pi, e_omega / omega*, clipped to [-5, 5]"),
        ("19+3k..21+3k", "k-th nearest obstacle: relative position, surface gap / (arena / 2)"),
    ],
    "target": [
        ("0-1", "own position / (arena / 2)"),
        ("2-3", "own velocity / robot max speed"),
        ("4+4i..7+4i", "robot i: relative position, relative velocity"),
        ("4+4n+3k..", "k-th nearest obstacle, as for a robot"),
    ],
}

STATE_LAYOUT = [
    ("4i..4i+3", "robot i: position / (arena / 2), velocity / robot max speed"),
    ("4n..4n+3", "target: position / (arena / 2), velocity / robot max speed"),
    ("4n+4+3k..4n+6+3k", "obstacle k: position / (arena / 2), radius / (arena / 2)"),
    ("4n+4+3m", "steps taken / steps of the episode, in [0, 1]"),
    ("then", "Circle, FigureEight: cos, sin of 2 pi t / period; RandomVelocity: the velocity "
     "the target tracks / robot max speed, steps before its next draw / resample_every; "
     "nothing for Stationary and Learned targets"),
]

RENDER_MODES = ["rgb_array"]

# What ``reset(options=...)`` takes.
RESET_OPTIONS = ("eval_episode",)


def check_seed(seed, what="seed"):
    """``seed`` as an int in [0, 2**64), or None; anything else is a
    ``ValueError`` naming it."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) < 2**64:
        raise ValueError(f"{what}: expected an integer in [0, 2**64) or None, got {seed!r}")
    return int(seed)


def check_options(options):
    """Refuses ``reset`` options this environment does not know, by name."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise TypeError(f"options: expected a dict or None, got {type(options).__name__}")
    unknown = [k for k in options if k not in RESET_OPTIONS]
    if unknown:
        raise ValueError(f"options: unknown keys {unknown}; the keys are {list(RESET_OPTIONS)}")
    return options


class EncircleParallelEnv(ParallelEnv):
    """One encirclement task (see the module doc). Build it with
    :func:`encircle.parallel_env`."""

    metadata = {"render_modes": RENDER_MODES, "name": "encircle_v0", "is_parallelizable": True, "render_fps": 10}

    def __init__(self, spec, seed=None, overrides=(), render_mode=None, path=None):
        seed = check_seed(seed)
        if render_mode not in (None, "rgb_array", "human"):
            raise ValueError(f"render_mode: {render_mode!r} is not one of None, 'rgb_array'")
        if render_mode == "human":
            logger.warn("encircle draws no window: render_mode='human' renders nothing; use 'rgb_array'")
        self.render_mode = render_mode
        self._raw = _encircle.RawEnv(os.fspath(spec), list(overrides), path, seed, render_mode == "rgb_array")
        # One frame per step, in simulated time.
        self.metadata = {**type(self).metadata, "render_fps": max(1, round(1.0 / self._raw.dt))}
        n = self._raw.robots
        self.possible_agents = [f"robot_{i}" for i in range(n)] + (["target"] if self._raw.learned_target else [])
        self.agents = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        bounds = [np.asarray(b, dtype=np.float32) for b in self._raw.obs_bounds()]
        self._obs_spaces = {a: spaces.Box(-b, b, dtype=np.float32) for a, b in zip(self.possible_agents, bounds)}
        self._act_spaces = {a: spaces.Box(-1.0, 1.0, (2,), np.float32) for a in self.possible_agents}
        low, high = self._raw.state_bounds()
        self.state_space = spaces.Box(np.asarray(low, np.float32), np.asarray(high, np.float32), dtype=np.float32)

    # -- spaces ---------------------------------------------------------
    def observation_space(self, agent):
        return self._obs_spaces[self._check_agent(agent)]

    def action_space(self, agent):
        return self._act_spaces[self._check_agent(agent)]

    # -- episode --------------------------------------------------------
    def reset(self, seed=None, options=None):
        """Starts an episode. Without options: the next training episode
        (``encircle train`` draws the same spawns in the same order; ``seed``
        restarts that stream). ``options={"eval_episode": k}``: evaluation
        episode ``k`` of the run seeded ``seed`` (default the spec's), the
        one ``encircle eval`` scores as number ``k``. Other option keys are
        refused."""
        k = check_options(options).get("eval_episode")
        if k is not None and (isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k < 2**32):
            raise ValueError(f"options['eval_episode']: expected an integer in [0, 2**32), got {k!r}")
        seed = check_seed(seed)
        self._raw.reset(seed, None if k is None else int(k))
        self.agents = list(self.possible_agents)
        return self._raw.reset_dicts()

    def step(self, actions: dict, accelerations=None):
        """One step for every live agent. ``actions``: ``{agent: (2,)}``.
        ``accelerations`` (optional, float64 ``(robots, 2)``, m/s^2) drives
        the robots directly, as a hand-written controller does in ``encircle
        eval`` (see :func:`encircle.baseline_policy`); robots' actions may
        then be left out."""
        if not self.agents:
            raise RuntimeError("step() after the episode ended (or before reset()): call reset() first")
        if not isinstance(actions, dict):
            raise TypeError(f"actions: expected a dict {{agent: action}}, got {type(actions).__name__}")
        acc = None
        if accelerations is not None:
            acc = np.ascontiguousarray(accelerations, dtype=np.float64)
            if acc.ndim != 2:
                raise ValueError(f"accelerations: expected shape ({self._raw.robots}, 2), got {acc.shape}")
        out = self._raw.step_dict(actions, acc)
        if self._raw.ended:
            self.agents = []
        return out

    def render(self):
        if self.render_mode is None:
            logger.warn("render() without a render_mode: make the environment with render_mode='rgb_array'")
            return None
        if self.render_mode == "human":
            return None
        return self._raw.render()

    def close(self):
        pass

    def state(self):
        """The global state (float32, inside ``state_space``; the layout of
        ``STATE_LAYOUT``). The exact float64 positions and velocities are
        ``raw.state()``."""
        return self._raw.global_state()

    # -- the rest of the task -------------------------------------------
    @property
    def raw(self):
        """The Rust environment (``encircle._encircle.RawEnv``)."""
        return self._raw

    @property
    def max_steps(self):
        return self._raw.max_steps

    def spec_ron(self) -> str:
        """The resolved spec (overrides and seed applied), in RON."""
        return self._raw.spec_ron()

    # -- helpers --------------------------------------------------------
    def _check_agent(self, agent):
        if agent not in self._index:
            raise KeyError(f"unknown agent {agent!r}; the agents are {self.possible_agents}")
        return agent


def parallel_env(spec, seed=None, overrides=(), render_mode=None, path=None) -> EncircleParallelEnv:
    """The task of ``spec`` (a packaged task's name such as
    ``"sim1_priority"`` or ``"sim1_priority_v0"``, see :func:`encircle.tasks`;
    a spec file; or a run directory) as a ``ParallelEnv``. ``overrides``: ``--set``-style
    ``"field.path=value"`` strings. ``seed``: replaces the spec's seed.
    ``path``: an evaluation path of the spec (e.g. ``"circle"``), default the
    training motion."""
    return EncircleParallelEnv(spec, seed=seed, overrides=overrides, render_mode=render_mode, path=path)


def env(spec, seed=None, overrides=(), render_mode=None, path=None):
    """The AEC version, through PettingZoo's own conversion."""
    from pettingzoo.utils import parallel_to_aec

    return parallel_to_aec(parallel_env(spec, seed=seed, overrides=overrides, render_mode=render_mode, path=path))
