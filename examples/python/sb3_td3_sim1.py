"""A real client: Stable-Baselines3's TD3 trained on Sim I from Python, then
scored by the harness's protocol with ``encircle.evaluate``.

One actor and one critic are shared by the three robots (parameter sharing:
each robot's local observation is one sub-environment of an SB3 ``VecEnv``,
all three stepping the same ``ParallelEnv``), with the paper's network size
(three hidden layers of 64). The paper trains an independent DDPG learner
per robot for 40,000 episodes; this is a few minutes on two cores.

    pip install ./python stable-baselines3==2.9.2   # torch comes with it
    python examples/python/sb3_td3_sim1.py --episodes 1000 --out runs/sb3_td3_sim1

It writes ``OUT/eval_train*.csv`` (the TD3 policy in the ``learned`` rows,
the baseline and do-nothing beside it, on the spec's seeded evaluation
episodes) and prints the aggregate rows.

With ``--study``, it trains every cell of a study that names this script in
its variant's ``trained_by`` (on the cell's own spec and seed), and writes
each cell's evaluations with ``encircle.evaluate_cell`` into the study
directory, beside the cells encircle trained; ``encircle report`` then
decides a claims file over both (the worked example of the README, "From
Python"):

    python examples/python/sb3_td3_sim1.py --study examples/python/sb3_td3_study.ron --out runs/sb3_td3_study
    encircle report runs/sb3_td3_study --claims examples/python/sb3_td3_claims.ron --out results/python_sb3

TD3's training (torch) is not bit-reproducible; its evaluation is: the same
policy gives the same files.
"""

from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import VecEnv

import encircle

ROOT = pathlib.Path(__file__).resolve().parents[2]


class RobotsAsVecEnv(VecEnv):
    """The robots of one encircle ParallelEnv as the sub-environments of an
    SB3 VecEnv: one shared policy acts for each robot on its own local
    observation; all end together (same-step auto-reset)."""

    def __init__(self, spec, seed, overrides=()):
        self.par = encircle.parallel_env(spec, seed=seed, overrides=overrides)
        self.robots = [a for a in self.par.possible_agents if a.startswith("robot_")]
        if len(self.robots) != len(self.par.possible_agents):
            raise ValueError("RobotsAsVecEnv: a learned target needs its own learner")
        first = self.robots[0]
        self.render_mode = None
        super().__init__(len(self.robots), self.par.observation_space(first), self.par.action_space(first))
        self._actions = None

    def _stack(self, obs):
        return np.stack([obs[a] for a in self.robots])

    def reset(self):
        obs, _ = self.par.reset()
        return self._stack(obs)

    def step_async(self, actions):
        self._actions = actions

    def step_wait(self):
        acts = {a: np.asarray(self._actions[i], dtype=np.float32) for i, a in enumerate(self.robots)}
        obs, rew, term, trunc, infos = self.par.step(acts)
        first = self.robots[0]
        done = term[first] or trunc[first]
        rewards = np.array([rew[a] for a in self.robots], dtype=np.float32)
        info_list = [dict(infos[a]) for a in self.robots]
        if done:
            for i, a in enumerate(self.robots):
                info_list[i]["terminal_observation"] = obs[a]
                info_list[i]["TimeLimit.truncated"] = trunc[first] and not term[first]
            obs, _ = self.par.reset()
        return self._stack(obs), rewards, np.full(len(self.robots), done), info_list

    def close(self):
        self.par.close()

    def get_attr(self, attr_name, indices=None):
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name, value, indices=None):
        setattr(self, attr_name, value)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        return [getattr(self, method_name)(*args, **kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * len(self._indices(indices))

    def _indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices


def train(spec, seed, episodes, overrides=()):
    """SB3 TD3 shared by the robots of ``spec``; returns the model, the
    env steps and the training wall time."""
    venv = RobotsAsVecEnv(spec, seed=seed, overrides=overrides)
    steps = episodes * venv.par.max_steps
    noise = NormalActionNoise(mean=np.zeros(2), sigma=0.2 * np.ones(2))
    model = TD3(
        "MlpPolicy",
        venv,
        learning_rate=1e-3,
        buffer_size=200_000,
        learning_starts=2_000,
        batch_size=128,
        action_noise=noise,
        policy_kwargs={"net_arch": [64, 64, 64]},
        seed=seed,
        verbose=0,
    )
    start = time.perf_counter()
    # One VecEnv step is one env step for the three robots.
    model.learn(total_timesteps=steps * venv.num_envs)
    return model, steps, time.perf_counter() - start, venv.num_envs


def as_policy(model):
    def policy(obs):
        return {a: model.predict(o, deterministic=True)[0] for a, o in obs.items()}

    return policy


def print_rows(rows):
    print("| path | controller | final abs e_rho (m) | abs e_phi (rad) | abs e_omega (rad/s) | success | enclosed | collisions/episode |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['path']} | {r['controller']} | {r['abs_e_rho']:.3f} | {r['abs_e_phi']:.3f} | {r['abs_e_omega']:.3f} | {r['success_rate']:.2f} | {r['enclosure_rate']:.2f} | {r['collisions_per_episode']:.2f} |")


def run_study(study, out, only=None):
    """Trains and evaluates each cell of ``study`` that this script trains
    (``trained_by`` names it), skipping cells already evaluated."""
    script = pathlib.Path(__file__).name
    for cell in encircle.study_cells(study):
        if not cell["trained_by"] or script not in cell["trained_by"]:
            continue
        if only is not None and cell["index"] not in only:
            continue
        done = pathlib.Path(out, "cells", cell["name"], "manifest.json")
        if done.is_file() and all(f'"eval_{p}"' in done.read_text() for p in cell["eval_paths"]):
            print(f"cell {cell['index']} {cell['name']}: already evaluated")
            continue
        episodes = int(next(o.split("=", 1)[1] for o in reversed(cell["overrides"]) if o.startswith("episode.episodes=")))
        model, steps, trained, robots = train(cell["spec_file"], cell["seed"], episodes, cell["overrides"])
        start = time.perf_counter()
        rows = encircle.evaluate_cell(as_policy(model), study, cell, out)
        print(f"cell {cell['index']} {cell['name']}: {episodes} episodes, {steps} env steps in {trained:.0f} s (TD3 shared by {robots} robots); evaluated in {time.perf_counter() - start:.0f} s")
        print_rows(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(ROOT / "reproductions" / "sim1_priority.ron"))
    ap.add_argument("--episodes", type=int, default=1000, help="training episodes (all robots act in each)")
    ap.add_argument("--eval-episodes", type=int, default=None, help="default: the spec's eval.episodes")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="runs/sb3_td3_sim1")
    ap.add_argument("--study", default=None, help="train and evaluate the cells of this study that name this script in trained_by, into OUT/cells/")
    ap.add_argument("--cell", type=int, action="append", default=None, help="with --study: only this cell (repeatable)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.study:
        run_study(args.study, args.out, args.cell)
        return
    model, steps, trained, robots = train(args.spec, args.seed, args.episodes)
    start = time.perf_counter()
    rows = encircle.evaluate(as_policy(model), args.spec, args.out, episodes=args.eval_episodes)
    scored = time.perf_counter() - start
    print(f"TD3 (SB3 {__import__('stable_baselines3').__version__}, shared by {robots} robots): {args.episodes} episodes, {steps} env steps in {trained:.0f} s; evaluated in {scored:.0f} s into {args.out}")
    print_rows(rows)


if __name__ == "__main__":
    main()
