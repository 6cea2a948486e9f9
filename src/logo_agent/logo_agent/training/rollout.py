"""Vectorised rollouts: N copies of an env stepped together, the batch a LOGO iteration uses.

The envs live in this process (``workers=0``; robot envs that step in two halves get every
command before any reply is awaited, so robots in other processes move at the same time) or
in ``workers`` worker processes (:class:`~logo_agent.envs.vector.SubprocessEnvs`, for
in-process simulators: each worker steps its share of the envs while the others step
theirs). Either way each step is one batched forward pass of the policy for all N envs, and
the batch is the same as stepping the envs one after the other (tested bit for bit).
"""
import logging
import math
from typing import Any, Dict, List, Optional, Tuple

from logo_agent.algo.logo import Batch
from logo_agent.core.policies import Policy, RunningMeanStd
from logo_agent.envs.vector import (  # noqa: F401 - make_env, split_step_env: public here
    InProcessEnvs, make_env, split_step_env, SubprocessEnvs, uses_ros,
)
import numpy as np
import torch

LOG = logging.getLogger(__name__)


class VectorRollout:
    """N copies of an env stepped together; :meth:`collect` gives a batch of T steps of each.

    ``workers=0``: the envs live in this process (:class:`~logo_agent.envs.vector.
    InProcessEnvs`; ``envs`` and ``split`` are theirs). Envs that step in two halves are sent
    their actions first, then every step is finished in env order, so robots behind them
    advance concurrently; two envs on the same robot (the same ROS namespace) keep the plain
    step. ``concurrent=False`` steps every env in turn with its plain ``step`` (the
    reference the concurrent rollout is tested and benchmarked against).

    ``workers=W >= 1``: the envs are spread over W worker processes
    (:class:`~logo_agent.envs.vector.SubprocessEnvs`; ``envs`` is empty). Robot envs on
    the ROS backend always live in this process (their robots already run elsewhere and step
    concurrently); for them ``workers`` is ignored, with a log line. ``context``: the
    multiprocessing context of the workers.

    Episodes run on across :meth:`collect` calls until :meth:`reseed` (the trainer reseeds
    before every batch: fresh episodes). :attr:`spec` describes the env (spaces, the robot
    envs' action table and observation names).
    """

    def __init__(self, env_id: str, kwargs: Dict[str, Any], num_envs: int, seed: int,
                 concurrent: bool = True, workers: int = 0, context: Any = None) -> None:
        if workers and uses_ros(env_id, kwargs):
            LOG.info('env.workers ignored for %s: ROS envs step concurrently in this process',
                     env_id)
            workers = 0
        self.workers = int(workers)
        self.vec: Any = (SubprocessEnvs(env_id, kwargs, num_envs, self.workers, context)
                         if self.workers else InProcessEnvs(env_id, kwargs, num_envs,
                                                            concurrent))
        try:
            self.spec = self.vec.spec
            self.space = self.spec.action_space
            self.discrete = hasattr(self.space, 'n')
            self.reseed(seed)
        except BaseException:
            # An env that fails its first reset (e.g. a robot that does not answer) must not
            # leave the others' resources running (ROS envs own spinning threads; workers).
            self.close()
            raise

    @property
    def num_envs(self) -> int:
        return self.vec.num_envs

    @property
    def envs(self) -> List[Any]:
        """The envs in this process (empty with workers)."""
        return getattr(self.vec, 'envs', [])

    @property
    def split(self) -> List[Optional[Any]]:
        """Per in-process env: the env that steps in two halves, or None (plain step)."""
        return getattr(self.vec, 'split', [])

    @split.setter
    def split(self, value: List[Optional[Any]]) -> None:
        self.vec.split = list(value)

    def reseed(self, seed: int) -> None:
        """Start fresh episodes: env ``i`` resets with seed ``seed + i``."""
        self.obs = self.vec.reset([seed + i for i in range(self.num_envs)])
        self.episode_return = np.zeros(self.num_envs)

    def collect(self, policy: Policy, rms: RunningMeanStd, steps_per_env: int,
                generator: torch.Generator) -> Tuple[Batch, List[float], Dict[str, float]]:
        """Step every env ``steps_per_env`` times with ``policy``; return the batch.

        Actions are drawn from ``generator``. Returns (batch, the returns of the episodes
        that ended in it, in the order they ended, env order within a step, and the
        training success/collision rates of those episodes: NaN when none ended or the env
        does not report them).

        The batch's ``next_obs`` is the step's own observation (the final one of an episode
        that ended, which GAE bootstraps from on truncation); ``terminated`` and
        ``truncated`` stay apart, and the last step is marked truncated where it did not
        terminate (the batch is cut there).
        """
        n, dtype = self.num_envs, next(policy.parameters()).dtype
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
                a, logp = policy.sample_with_log_prob(x, generator=generator)
            logps.append(logp)
            acts.append(a)
            a_np = a.numpy()
            step = self.vec.step(a_np if self.discrete
                                 else np.clip(a_np, self.space.low, self.space.high))
            rewards[t], term[t], trunc[t] = step.reward, step.terminated, step.truncated
            raw_next[t] = step.obs
            self.episode_return += step.reward
            for i in np.flatnonzero(step.terminated | step.truncated):
                info = step.infos[int(i)]
                finished.append(float(self.episode_return[i]))
                if 'is_success' in info:
                    reports_success = True
                    successes.append(float(info['is_success']))
                    succeeded[t, i] = bool(step.terminated[i] and info['is_success'])
                if 'collision' in info:
                    collisions.append(float(bool(info['collision'])))
                self.episode_return[i] = 0.0
            self.obs = step.next_obs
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
        """Close the envs (and their workers); idempotent."""
        self.vec.close()
