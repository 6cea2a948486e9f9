"""Sparse-reward MuJoCo tasks of the paper (section 6.1) on Gymnasium ``-v5``.

``SparseForwardReward`` (SparseHopper-v5, SparseHalfCheetah-v5, SparseWalker2d-v5): the reward
is +1 on every step at which the torso's x position is more than ``threshold`` (2 / 20 / 2)
ahead of its position at reset, 0 otherwise; observation, action, termination and time limit
(1000 steps) are those of the dense ``-v5`` env.

``DelayedReward`` (DelayedInvertedDoublePendulum-v5): the dense reward is accumulated and paid
in one lump at the end of the episode (termination or time limit), 0 at every other step, as
the authors' ``DelayRewardWrapper`` with a delay of 1000 steps.

Both keep the dense reward in ``info['dense_reward']``; evaluation uses the dense env.

Each is also registered under the ``logo_agent/`` namespace (:data:`NAMESPACED`):
``logo_agent/HopperSparse-v5``, ``logo_agent/HalfCheetahSparse-v5``,
``logo_agent/Walker2dSparse-v5``, ``logo_agent/InvertedDoublePendulumDelayed-v5``, with a
``vector_entry_point`` (:mod:`logo_agent.envs.gym_vector`; ``workers=N`` steps them over N
worker processes).
"""
from typing import Any, Dict, Tuple

import gymnasium
import numpy as np

SPARSE_FORWARD = {
    'SparseHopper-v5': ('Hopper-v5', 2.0),
    'SparseHalfCheetah-v5': ('HalfCheetah-v5', 20.0),
    'SparseWalker2d-v5': ('Walker2d-v5', 2.0),
}
DELAYED = {'DelayedInvertedDoublePendulum-v5': 'InvertedDoublePendulum-v5'}
#: ``logo_agent/`` id -> the id above it stands for.
NAMESPACED = {
    'logo_agent/HopperSparse-v5': 'SparseHopper-v5',
    'logo_agent/HalfCheetahSparse-v5': 'SparseHalfCheetah-v5',
    'logo_agent/Walker2dSparse-v5': 'SparseWalker2d-v5',
    'logo_agent/InvertedDoublePendulumDelayed-v5': 'DelayedInvertedDoublePendulum-v5',
}


class SparseForwardReward(gymnasium.Wrapper):
    """+1 per step once the x displacement from the start exceeds ``threshold``."""

    def __init__(self, env: gymnasium.Env, threshold: float) -> None:
        super().__init__(env)
        self.threshold = float(threshold)
        self._x0 = 0.0

    def _x(self) -> float:
        return float(self.env.unwrapped.data.qpos[0])

    def reset(self, **kwargs: Any) -> Tuple[np.ndarray, Dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._x0 = self._x()
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        info['dense_reward'] = float(reward)
        sparse = 1.0 if self._x() - self._x0 > self.threshold else 0.0
        return obs, sparse, terminated, truncated, info


class DelayedReward(gymnasium.Wrapper):
    """Pay the episode's accumulated dense reward at its last step, 0 before."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self._acc = 0.0

    def reset(self, **kwargs: Any):
        self._acc = 0.0
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        info['dense_reward'] = float(reward)
        self._acc += float(reward)
        out = 0.0
        if terminated or truncated:
            out, self._acc = self._acc, 0.0
        return obs, out, terminated, truncated, info


def make_sparse_forward(env_id: str, **kwargs: Any) -> gymnasium.Env:
    base, threshold = SPARSE_FORWARD[env_id]
    threshold = kwargs.pop('threshold', threshold)
    return SparseForwardReward(gymnasium.make(base, **kwargs), threshold)


def make_delayed(env_id: str, **kwargs: Any) -> gymnasium.Env:
    return DelayedReward(gymnasium.make(DELAYED[env_id], **kwargs))


def make_env(env_id: str, **kwargs: Any) -> gymnasium.Env:
    """Make one of the ids of :data:`SPARSE_FORWARD` or :data:`DELAYED`."""
    if env_id in SPARSE_FORWARD:
        return make_sparse_forward(env_id, **kwargs)
    return make_delayed(env_id, **kwargs)


def register() -> None:
    """Register the sparse MuJoCo ids (idempotent)."""
    for env_id in SPARSE_FORWARD:
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=make_sparse_forward,
                               kwargs={'env_id': env_id}, disable_env_checker=True)
    for env_id in DELAYED:
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=make_delayed,
                               kwargs={'env_id': env_id}, disable_env_checker=True)
    for env_id, legacy in NAMESPACED.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point='logo_agent.envs.mujoco_sparse:make_env',
                               vector_entry_point='logo_agent.envs.gym_vector:mujoco_vector',
                               kwargs={'env_id': legacy}, disable_env_checker=True)
