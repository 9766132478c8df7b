"""The vector environment as a TorchRL ``EnvBase``: ``num_envs`` copies of
a task stepped in one Rust call, in the tensordict layout of TorchRL's
multi-agent wrappers (VMAS, PettingZoo), so TorchRL's collectors and
BenchMARL-style training loops take the fast path.

>>> from encircle.torchrl import TorchRLVectorEnv
>>> env = TorchRLVectorEnv("sim1_priority", num_envs=1024, seed=1, threads=2)
>>> data = env.rollout(100, break_when_any_done=False)
>>> data["next", "agents", "observation"].shape   # (1024, 100, robots, obs_dim)

Layout (``E`` = ``num_envs``, ``n`` robots; every float is float32):

- ``("agents", "observation")`` ``(E, n, obs_dim)``, bounded as
  ``parallel_env``'s observation spaces; ``("agents", "action")`` ``(E, n,
  2)`` in ``[-1, 1]``; ``("agents", "reward")`` ``(E, n, 1)``, each robot's
  own reward; ``("agents", "done" | "terminated" | "truncated")`` ``(E, n,
  1)``, and the same at the root, ``(E, 1)`` (every agent of a
  sub-environment ends together). The group's name is ``group``.
- With a learned target (Sim III) a second group, ``"target"``, of one
  agent: ``("target", "observation")`` ``(E, 1, target_obs_dim)``,
  ``("target", "action")`` ``(E, 1, 2)``, its reward and done entries.

Auto-reset: the Rust vector environment resets a sub-environment in the
step that ends its episode. Here that step's ``"next"`` observation is the
episode's true last one, with ``done`` set; the new episode's first
observation is held back until TorchRL's partial ``reset`` (the ``"_reset"``
mask a collector or ``rollout(break_when_any_done=False)`` passes for the
sub-environments that are done), which returns it without stepping
anything. So a rollout is the vector environment's episodes, bit for bit
(rewards: its float64 values rounded to float32). A ``reset()`` with no
mask, or with every sub-environment marked while not all are done, resets
every sub-environment (each plays its next episode); a partial mask must
mark exactly the sub-environments that are done. Stepping while some are
done and not yet reset is refused.

``set_seed(s)`` makes the next full reset restart sub-environment ``i``
from ``s + i``, as ``VectorEnv.reset(seed=s)`` does; ``seed`` at
construction is the same. Only CPU tensors: the simulator runs in Rust.

Needs ``torchrl`` (tested with torchrl 0.15.0, tensordict 0.15.7, torch
2.16.0); without it importing this module raises an ``ImportError`` saying
so.
"""

from __future__ import annotations

try:
    import torch
    from tensordict import TensorDict
    from torchrl.data import Bounded, Categorical, Composite, Unbounded
    from torchrl.envs import EnvBase
except ImportError as err:  # pragma: no cover - depends on the installation
    raise ImportError(
        "encircle.torchrl needs PyTorch and TorchRL: pip install torchrl "
        "(tested with torchrl==0.15.0, tensordict==0.15.7, torch==2.16.0); "
        f"importing them failed: {err}"
    ) from err

import numpy as np

from .parallel import check_seed
from .vector import VectorEnv

__all__ = ["TorchRLVectorEnv", "torchrl_env"]


class TorchRLVectorEnv(EnvBase):
    """``num_envs`` copies of the task of ``spec`` as a batched TorchRL
    environment (see the module doc). ``spec``, ``seed``, ``overrides``,
    ``path`` and ``threads`` are those of :func:`encircle.vector_env`;
    ``group`` names the robots' group (``"agents"``, as TorchRL's VMAS
    wrapper names a lone group)."""

    def __init__(self, spec, num_envs, seed=None, overrides=(), path=None, threads=1, group="agents", device="cpu"):
        if torch.device(device).type != "cpu":
            raise ValueError(f"device: the simulator runs on the CPU; got {device!r} (move the data with a transform or the collector's device)")
        if group == "target":
            raise ValueError("group: 'target' is the learned target's group; name the robots' group otherwise")
        vec = VectorEnv(spec, num_envs, seed=seed, overrides=overrides, path=path, threads=threads)
        e, n = vec.num_envs, vec.robots
        super().__init__(device="cpu", batch_size=torch.Size([e]))
        self.vector_env = vec
        self._raw = vec._raw
        self.group = group
        self.robots = n
        self.learned_target = len(vec.agents) > n
        self.group_map = {group: vec.agents[:n]}
        if self.learned_target:
            self.group_map["target"] = ["target"]
        self._sizes = {group: n, "target": 1}
        self._st = _Between()

        obs = {group: vec.single_observation_space}
        if self.learned_target:
            t = vec.single_target_observation_space
            obs["target"] = type(t)(t.low[None], t.high[None], dtype=np.float32)
        f32 = torch.float32
        observation, action, reward = Composite(shape=(e,)), Composite(shape=(e,)), Composite(shape=(e,))
        done = Composite({k: Categorical(2, (e, 1), dtype=torch.bool) for k in _DONE_KEYS}, shape=(e,))
        for g, space in obs.items():
            k = self._sizes[g]
            low = torch.as_tensor(np.broadcast_to(space.low, (e, *space.shape)).copy())
            high = torch.as_tensor(np.broadcast_to(space.high, (e, *space.shape)).copy())
            observation[g] = Composite({"observation": Bounded(low, high, (e, *space.shape), dtype=f32)}, shape=(e, k))
            action[g] = Composite({"action": Bounded(-1.0, 1.0, (e, k, 2), dtype=f32)}, shape=(e, k))
            reward[g] = Composite({"reward": Unbounded((e, k, 1), dtype=f32)}, shape=(e, k))
            done[g] = Composite({d: Categorical(2, (e, k, 1), dtype=torch.bool) for d in _DONE_KEYS}, shape=(e, k))
        self.observation_spec = observation
        self.action_spec = action
        self.reward_spec = reward
        self.done_spec = done
        self._set_seed(seed)

    @property
    def num_envs(self):
        return self.vector_env.num_envs

    def _set_seed(self, seed):
        self._st.seed = check_seed(seed)

    def _out(self, robots, target, flags, rewards=None):
        """The tensordict TorchRL reads: observations, the done entries of
        ``flags`` ((3, E) bool: done, terminated, truncated) and, after a
        step, ``rewards`` ((E, agents) float32)."""
        e = self.num_envs
        root = torch.from_numpy(flags[:, :, None])
        source = dict(zip(_DONE_KEYS, root))
        groups = [(self.group, 0, self.robots, torch.from_numpy(robots))]
        if self.learned_target:
            groups.append(("target", self.robots, 1, torch.from_numpy(target[:, None])))
        for name, first, k, obs in groups:
            entry = dict(zip(_DONE_KEYS, torch.from_numpy(np.repeat(flags[:, :, None, None], k, axis=2))))
            entry["observation"] = obs
            if rewards is not None:
                entry["reward"] = torch.from_numpy(rewards[:, first:first + k, None])
            source[name] = TensorDict(entry, batch_size=(e, k))
        return TensorDict(source, batch_size=(e,))

    def _reset(self, tensordict=None, **kwargs):
        mask = _reset_mask(tensordict, self.group, self.learned_target)
        e = self.num_envs
        st = self._st
        pending = st.pending
        if mask is None or st.obs is None or (mask.all() and not (pending is not None and pending.all())):
            robots, infos = self.vector_env.reset(seed=st.seed)
            target = infos.get("target_obs")
            st.seed = None
        elif not mask.any() or (pending is not None and np.array_equal(mask, pending)):
            # The sub-environments that ended were reset by the step that
            # ended them: hand over the observations it held back.
            robots, target = st.obs, st.target_obs
        else:
            done = [] if pending is None else np.flatnonzero(pending).tolist()
            raise RuntimeError(
                f"a partial reset of sub-environments {np.flatnonzero(mask).tolist()}, but {done} are the ones done: "
                "a sub-environment resets when its episode ends, so a partial reset marks exactly those (or reset all)"
            )
        st.obs, st.target_obs, st.pending = robots, target, None
        return self._out(robots, target, np.zeros((3, e), bool))

    def _step(self, tensordict):
        st = self._st
        if st.pending is not None:
            raise RuntimeError(
                f"sub-environments {np.flatnonzero(st.pending).tolist()} are done: reset them first "
                "(env.reset(td) with td['_reset'] set where done, as TorchRL's collectors and rollout do)"
            )
        if st.obs is None:
            raise RuntimeError("step() before reset(): call reset() first")
        if "_step" in tensordict.keys() and not bool(tensordict.get("_step").all()):
            raise RuntimeError("partial steps ('_step' not all True): every sub-environment steps together")
        a = tensordict.get((self.group, "action"))
        if self.learned_target:
            a = torch.cat([a, tensordict.get(("target", "action"))], dim=1)
        a = a.detach()
        if a.dtype != torch.float32 or not a.is_contiguous() or a.device.type != "cpu":
            a = a.to("cpu", torch.float32).contiguous()
        robots, target, rewards, terminated, truncated, final_robots, final_target, ended = self._raw.step(a.numpy())
        out = self._out(final_robots, final_target, np.stack([ended, terminated, truncated]), rewards.astype(np.float32))
        st.obs, st.target_obs = robots, target
        st.pending = ended if ended.any() else None
        return out


_DONE_KEYS = ("done", "terminated", "truncated")


class _Between:
    """What one call leaves for the next (a plain object: setting an
    attribute of an ``EnvBase`` goes through ``torch.nn.Module``)."""

    __slots__ = ("seed", "obs", "target_obs", "pending")

    def __init__(self):
        self.seed = None
        self.obs = None  # the last raw step's observations (a done sub-environment's: its new episode's first)
        self.target_obs = None
        self.pending = None  # which sub-environments are done and not yet reset (numpy bool), or None


def _reset_mask(tensordict, group, learned_target):
    """The (E,) numpy bool mask of a partial reset, or None for a full one."""
    if tensordict is None:
        return None
    mask = None
    for key in ("_reset", (group, "_reset"), ("target", "_reset") if learned_target else None):
        if key is None:
            continue
        m = tensordict.get(key, None)
        if m is None:
            continue
        m = m.reshape(m.shape[0], -1).any(-1).cpu().numpy()
        mask = m if mask is None else mask | m
    return mask


def torchrl_env(spec, num_envs, seed=None, overrides=(), path=None, threads=1, group="agents") -> TorchRLVectorEnv:
    """``num_envs`` copies of the task of ``spec`` as a TorchRL environment
    (see :class:`TorchRLVectorEnv`)."""
    return TorchRLVectorEnv(spec, num_envs, seed=seed, overrides=overrides, path=path, threads=threads, group=group)
