"""Vectorised rollouts: N copies of an env stepped together, the batch a LOGO iteration uses.

Envs that step in two halves (``send_action`` / ``finish_step``, the robot envs) get every
command before any reply is awaited, so robots in other processes (ROS sim nodes, real robots)
move at the same time; other envs take the plain ``step``. The results are the same as
stepping the envs one after the other.
"""
import math
from typing import Any, Dict, List, Optional, Tuple

import gymnasium
from gymnasium import Wrapper
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker
from logo_agent.algo.logo import Batch
from logo_agent.core.config import ConfigError
from logo_agent.core.policies import Policy, RunningMeanStd
from logo_agent.envs import register_all
import numpy as np
import torch


def make_env(env_id: str, kwargs: Optional[Dict[str, Any]] = None):
    """``gymnasium.make(env_id, **kwargs)`` with this package's envs registered.

    An id gymnasium cannot make raises :class:`ConfigError` naming ``env.id``.
    """
    register_all()
    try:
        return gymnasium.make(env_id, **(kwargs or {}))
    except gymnasium.error.Error as exc:
        raise ConfigError(f'env.id: cannot make {env_id!r}: {exc}') from None


def split_step_env(env: Any) -> Optional[Any]:
    """Return the env under ``env`` that steps in two halves, or None.

    Two halves: ``send_action(a)`` hands the command over and returns at once,
    ``finish_step()`` waits for the outcome and returns what ``step(a)`` would. Only the
    wrappers ``gymnasium.make`` adds on its own (OrderEnforcing, PassiveEnvChecker: neither
    changes a step's result) may sit above it; under any other wrapper (TimeLimit, say) the
    env keeps its plain ``step``.
    """
    while isinstance(env, Wrapper):
        if type(env) not in (OrderEnforcing, PassiveEnvChecker):
            return None
        env = env.env
    if callable(getattr(env, 'send_action', None)) and callable(getattr(env, 'finish_step',
                                                                        None)):
        return env
    return None


class VectorRollout:
    """N copies of an env stepped together; episodes continue across iterations.

    Envs that step in two halves (:func:`split_step_env`) are sent their actions first, then
    every step is finished in env order, so robots behind them advance concurrently. Two envs
    on the same robot (the same ROS namespace) keep the plain step: their commands must not
    overlap. ``split[i]`` is the env under ``envs[i]`` that gets the two halves, or None
    (plain step). ``concurrent=False`` steps every env in turn with its plain ``step`` (the
    reference the concurrent rollout is tested and benchmarked against).
    """

    def __init__(self, env_id: str, kwargs: Dict[str, Any], num_envs: int, seed: int,
                 concurrent: bool = True) -> None:
        self.envs = []
        try:
            for _ in range(num_envs):
                self.envs.append(make_env(env_id, kwargs))
            self.space = self.envs[0].action_space
            self.discrete = hasattr(self.space, 'n')
            self.split: List[Optional[Any]] = [
                split_step_env(env) if concurrent else None for env in self.envs]
            robots = [getattr(getattr(inner, 'backend', None), 'namespace', None)
                      for inner in self.split]
            for i, robot in enumerate(robots):
                if robot is not None and robots.count(robot) > 1:
                    self.split[i] = None
            self.reseed(seed)
        except BaseException:
            # An env that fails its first reset (e.g. a robot that does not answer) must not
            # leave the others' resources running (ROS envs own spinning threads).
            self.close()
            raise

    def reseed(self, seed: int) -> None:
        self.obs = np.stack([env.reset(seed=seed + i)[0] for i, env in enumerate(self.envs)])
        for i, env in enumerate(self.envs):
            env.action_space.seed(seed + i)
        self.episode_return = np.zeros(len(self.envs))

    def collect(self, policy: Policy, rms: RunningMeanStd, steps_per_env: int,
                generator: torch.Generator) -> Tuple[Batch, List[float], Dict[str, float]]:
        n, dtype = len(self.envs), next(policy.parameters()).dtype
        raw = np.zeros((steps_per_env, n) + self.obs.shape[1:])
        raw_next = np.zeros_like(raw)
        rewards = np.zeros((steps_per_env, n))
        term = np.zeros((steps_per_env, n), dtype=bool)
        trunc = np.zeros((steps_per_env, n), dtype=bool)
        succeeded = np.zeros((steps_per_env, n), dtype=bool)
        reports_success = False
        acts, logps, finished = [], [], []
        successes, collisions = [], []
        for t in range(steps_per_env):
            raw[t] = self.obs
            x = torch.as_tensor(rms.normalize(self.obs), dtype=dtype)
            with torch.no_grad():
                a = policy.sample(x, generator=generator)
                logps.append(policy.log_prob(x, a))
            acts.append(a)
            a_np = a.numpy()
            env_actions = [int(a_np[i]) if self.discrete else np.clip(
                a_np[i], self.space.low, self.space.high) for i in range(n)]
            # Every robot gets its command before any reply is awaited: they move together.
            for split, env_a in zip(self.split, env_actions):
                if split is not None:
                    split.send_action(env_a)
            for i, env in enumerate(self.envs):
                split = self.split[i]
                if split is not None:
                    obs, r, te, tr, info = split.finish_step()
                else:
                    obs, r, te, tr, info = env.step(env_actions[i])
                rewards[t, i], term[t, i], trunc[t, i] = r, te, tr
                raw_next[t, i] = obs
                self.episode_return[i] += r
                if te or tr:
                    finished.append(float(self.episode_return[i]))
                    if 'is_success' in info:
                        reports_success = True
                        successes.append(float(info['is_success']))
                        succeeded[t, i] = bool(te and info['is_success'])
                    if 'collision' in info:
                        collisions.append(float(bool(info['collision'])))
                    self.episode_return[i] = 0.0
                    obs, _ = env.reset()
                self.obs[i] = obs
        # The rollout is cut after steps_per_env: GAE bootstraps there (like truncation).
        trunc[-1] |= ~term[-1]
        batch = Batch(
            obs=torch.as_tensor(rms.normalize(raw), dtype=dtype),
            next_obs=torch.as_tensor(rms.normalize(raw_next), dtype=dtype),
            raw_obs=raw,
            actions=torch.stack(acts),
            log_probs=torch.stack(logps),
            rewards=torch.as_tensor(rewards, dtype=dtype),
            terminated=torch.as_tensor(term), truncated=torch.as_tensor(trunc),
            succeeded=torch.as_tensor(succeeded) if reports_success else None)
        extra = {'train_success_rate': float(np.mean(successes)) if successes else math.nan,
                 'train_collision_rate': float(np.mean(collisions)) if collisions else math.nan}
        return batch, finished, extra

    def close(self) -> None:
        for env in self.envs:
            env.close()
