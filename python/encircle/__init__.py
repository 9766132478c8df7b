"""encircle from Python: the multi-robot target-encirclement tasks of the
encircle reproduction harness as PettingZoo and Gymnasium environments, with
the same physics, seeds and metrics as the ``encircle`` command line, bit for
bit.

>>> import encircle
>>> env = encircle.parallel_env("sim1_priority", seed=1)  # or a spec file
>>> obs, infos = env.reset()
>>> obs, rewards, terminations, truncations, infos = env.step(
...     {a: env.action_space(a).sample() for a in env.agents})
"""

from ._encircle import __version__
from .evaluate import evaluate, evaluate_cell, study_cells
from .parallel import OBSERVATION_LAYOUT, STATE_LAYOUT, EncircleParallelEnv, env, parallel_env
from .policies import BaselinePolicy, TrainedPolicy, baseline_policy, load_policy
from .single import SingleAgentEnv
from .tasks import gymnasium_id, register_gymnasium, task_text, tasks
from .vector import VectorEnv, vector_env

register_gymnasium()

__all__ = [
    "__version__",
    "OBSERVATION_LAYOUT",
    "STATE_LAYOUT",
    "EncircleParallelEnv",
    "env",
    "evaluate",
    "evaluate_cell",
    "study_cells",
    "parallel_env",
    "BaselinePolicy",
    "TrainedPolicy",
    "baseline_policy",
    "load_policy",
    "SingleAgentEnv",
    "gymnasium_id",
    "task_text",
    "tasks",
    "VectorEnv",
    "vector_env",
]
