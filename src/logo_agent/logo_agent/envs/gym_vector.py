"""Our vector envs (:mod:`logo_agent.envs.vector`) as a ``gymnasium.vector.VectorEnv``.

``gymnasium.make_vec('logo_agent/Waypoint-v0', num_envs=8)`` builds this through the ids'
``vector_entry_point``: the envs live in this process (the PyBullet robots share one physics
world, see :class:`~logo_agent.envs.vector.InProcessEnvs`), or over ``workers`` worker
processes (:class:`~logo_agent.envs.vector.SubprocessEnvs`, for MuJoCo).

Autoreset: ``AutoresetMode.SAME_STEP``, as our vector envs do it. An env whose episode ended
is reset in the same step; ``step`` returns the reset observation, and the ended episode's
last observation and info are in ``infos['final_obs']`` / ``infos['final_info']`` (masked by
``infos['_final_obs']``). Env ``i`` is reset with seed ``seed + i``.
"""
from typing import Any, Dict, Optional

import gymnasium
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from logo_agent.envs.vector import InProcessEnvs, SubprocessEnvs
import numpy as np


class LogoVectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` copies of ``env_id`` stepped together (see the module docstring)."""

    metadata = {'autoreset_mode': AutoresetMode.SAME_STEP, 'render_modes': []}

    def __init__(self, env_id: str, num_envs: int = 1, workers: int = 0,
                 **kwargs: Any) -> None:
        if num_envs < 1:
            raise ValueError(f'num_envs must be >= 1, got {num_envs}')
        self.envs = (SubprocessEnvs(env_id, kwargs, num_envs, workers) if workers
                     else InProcessEnvs(env_id, kwargs, num_envs))
        self.num_envs = num_envs
        self.single_observation_space = self.envs.spec.observation_space
        self.single_action_space = self.envs.spec.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._next_seed = 0

    def reset(self, *, seed: Optional[int] = None,
              options: Optional[Dict[str, Any]] = None):
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0] >> 1)
        obs = self.envs.reset([int(seed) + i for i in range(self.num_envs)])
        return obs.astype(self.single_observation_space.dtype), {}

    def step(self, actions: Any):
        step = self.envs.step(list(actions))
        infos: Dict[str, Any] = {}
        if step.infos:
            ended = np.zeros(self.num_envs, dtype=bool)
            ended[list(step.infos)] = True
            final_obs = np.empty(self.num_envs, dtype=object)
            final_info = np.empty(self.num_envs, dtype=object)
            for i, info in step.infos.items():
                final_obs[i], final_info[i] = step.obs[i], info
            infos = {'final_obs': final_obs, '_final_obs': ended,
                     'final_info': final_info, '_final_info': ended}
        dtype = self.single_observation_space.dtype
        return (step.next_obs.astype(dtype), step.reward, step.terminated, step.truncated,
                infos)

    def close_extras(self, **kwargs: Any) -> None:
        self.envs.close()


def robot_vector(num_envs: int = 1, **kwargs: Any) -> LogoVectorEnv:
    """``vector_entry_point`` of the robot ids: their kwargs name the task and the backend."""
    return LogoVectorEnv('logo_agent/KinematicWaypoint-v0', num_envs, **kwargs)


def mujoco_vector(num_envs: int = 1, *, env_id: str, **kwargs: Any) -> LogoVectorEnv:
    """``vector_entry_point`` of the MuJoCo ids: ``env_id`` (their kwargs) is the single env."""
    return LogoVectorEnv(env_id, num_envs, **kwargs)
