"""A Gymnasium single-agent view of a task: one agent learns, the others
follow a fixed controller. For single-agent libraries (Stable-Baselines3,
CleanRL) and ``gymnasium.utils.env_checker.check_env``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from .parallel import RENDER_MODES, EncircleParallelEnv, check_seed


class SingleAgentEnv(gym.Env):
    """Agent ``agent`` (``"robot_0"`` by default, or ``"target"`` in Sim III)
    acts; ``others`` drives every other robot: ``"baseline"`` (the classical
    controller), ``"do_nothing"`` (zero acceleration) or a callable mapping
    ``{agent: obs}`` to ``{agent: action}`` (e.g. :func:`encircle.load_policy`).
    A learned target that is not the learning agent takes its action from a
    callable ``others``, else stands still (zero acceleration). The reward is
    the learning agent's own. Pickles and deep-copies as the parallel
    environment does (a callable ``others`` is copied with it; pickling
    needs it picklable). Gymnasium ids ``encircle/<Task>-v0`` (e.g.
    ``gymnasium.make("encircle/Sim1Priority-v0")``) build this view of each
    packaged task."""

    metadata = {"render_modes": RENDER_MODES, "render_fps": 10}

    def __init__(self, spec, agent="robot_0", others="baseline", seed=None, overrides=(), render_mode=None, path=None):
        super().__init__()
        self._par = EncircleParallelEnv(spec, seed=seed, overrides=overrides, render_mode=render_mode, path=path)
        if agent not in self._par.possible_agents:
            raise ValueError(f"agent: {agent!r} is not one of {self._par.possible_agents}")
        if not (callable(others) or others in ("baseline", "do_nothing")):
            raise ValueError(f"others: expected 'baseline', 'do_nothing' or a callable, got {others!r}")
        self.agent = agent
        self.others = others
        self.render_mode = render_mode
        self.observation_space = self._par.observation_space(agent)
        self.action_space = self._par.action_space(agent)
        self._obs = None
        raw = self._par.raw
        self._robots = raw.robots
        self._index = self._par.possible_agents.index(agent)
        self._dt = raw.dt
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / self._dt))}

    def reset(self, *, seed=None, options=None):
        seed = check_seed(seed)
        super().reset(seed=seed)
        obs, infos = self._par.reset(seed=seed, options=options)
        self._obs = obs
        return obs[self.agent], infos[self.agent]

    def step(self, action):
        if self._obs is None:
            raise RuntimeError("step() before reset(): call reset() before step()")
        raw = self._par.raw
        a = np.asarray(action, dtype=np.float32)
        if a.shape != (2,):
            raise ValueError(f"action: expected shape (2,), got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action: not finite: {a.tolist()}")
        others = self._other_actions()
        acc = self._robot_accelerations(others)
        actions = {}
        if self.agent == "target":
            actions["target"] = a
        else:
            acc[self._index] = raw.accel(self._index, a)
            if raw.learned_target:
                actions["target"] = others.get("target", np.zeros(2, np.float32))
        obs, rew, term, trunc, infos = self._par.step(actions, accelerations=acc)
        self._obs = obs
        return obs[self.agent], rew[self.agent], term[self.agent], trunc[self.agent], infos[self.agent]

    def render(self):
        return self._par.render()

    def close(self):
        self._par.close()

    @property
    def parallel_env(self) -> EncircleParallelEnv:
        return self._par

    def _other_actions(self):
        if not callable(self.others):
            return {}
        given = {k: v for k, v in self._obs.items() if k != self.agent}
        return self.others(given)

    def _robot_accelerations(self, others):
        raw = self._par.raw
        if self.others == "baseline":
            return np.array(raw.baseline_accelerations())
        acc = np.zeros((self._robots, 2))
        if callable(self.others):
            for i in range(self._robots):
                name = f"robot_{i}"
                if name != self.agent:
                    acc[i] = raw.accel(i, np.asarray(others[name], dtype=np.float32).tolist())
        return acc
