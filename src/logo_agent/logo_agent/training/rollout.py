"""Vectorised rollouts: N copies of an env stepped together, the batch a LOGO iteration uses.

The envs live in this process (``workers=0``; robot envs that step in two halves get every
command before any reply is awaited, so robots in other processes move at the same time) or
in ``workers`` worker processes (:class:`~logo_agent.envs.vector.SubprocessEnvs`, for
in-process simulators: each worker steps its share of the envs while the others step
theirs). Either way each step is one batched forward pass of the policy for all N envs (in
numpy: :class:`ActionSampler`; the batch's log-probabilities are then computed in one torch
pass), and the batch is the same as stepping the envs one after the other (tested bit for
bit).

With ``collect_in_workers`` each share of the envs (the trainer's and each worker's)
collects its whole part of the batch with its own copy of the policy, one forward pass per
step for the share's envs, and every env draws its actions from a stream of its own
(:func:`env_seeds`): the processes exchange one message per batch instead of one per step.
The shares are merged (:func:`merge_steps`) into the batch all envs stepped together would
give with those streams and that rounding (tested bit for bit against each share collected
in this process).
"""
import logging
import math
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Tuple, Union

from logo_agent.algo.logo import Batch
from logo_agent.core.inference import NumpyPolicy
from logo_agent.core.policies import mlp_linears, Policy, RunningMeanStd
from logo_agent.envs.vector import (  # noqa: F401 - make_env, split_step_env: public here
    InProcessEnvs, make_env, split_step_env, SubprocessEnvs, uses_ros,
)
import numpy as np
import torch

LOG = logging.getLogger(__name__)


class Steps(NamedTuple):
    """``steps_per_env`` steps of a set of envs, as plain arrays (time-major, (T, n, ...)).

    ``ended``, ``successes`` and ``collisions`` list ``(t, env, value)`` per ended episode
    (its return, ``info['is_success']``, ``info['collision']``), in the order the episodes
    ended, env order within a step. ``obs`` and ``episode_return`` are where the envs stand
    after the last step (the next collect goes on from there).
    """

    raw_obs: np.ndarray
    raw_next_obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray       # the envs' own truncations (not the batch cut)
    succeeded: np.ndarray
    reports_success: bool
    ended: List[Tuple[int, int, float]]
    successes: List[Tuple[int, int, float]]
    collisions: List[Tuple[int, int, float]]
    obs: np.ndarray
    episode_return: np.ndarray


Generators = Union[torch.Generator, Sequence[torch.Generator]]


class ActionSampler:
    """Draws a rollout's actions from a snapshot of a policy, in numpy.

    A rollout asks for the actions of a few envs at every step. In torch that is a dozen
    small operator calls of 10-20 us of dispatch each: about 330 us for 4 rows of the
    128x128 network, against about 30 us for the same forward pass in numpy
    (:class:`~logo_agent.core.inference.NumpyPolicy`, float64). The snapshot (the
    parameters, and ``rms``'s normalisation of the raw observations) is taken at
    construction: build one per batch.

    The randomness comes from the torch generators the trainer seeds and checkpoints
    (``generator``: one stream for all rows, or one per row, i.e. per env):

    - categorical: ``argmax_i p_i / e_i`` with ``e_i ~ Exp(1)`` drawn by ``exponential_`` in
      the policy's dtype: the race ``torch.multinomial`` runs for one draw, so the actions
      are the ones ``Policy.sample`` draws from the same stream (an action of probability 0
      is never drawn);
    - Gaussian: ``mean + exp(log_std) * noise``, ``noise`` from ``torch.randn`` in the
      policy's dtype, as ``Policy.sample`` draws it.

    So a rollout draws what it drew with the torch forward pass, except where two actions'
    ratios ``p_i / e_i`` (or a Gaussian mean) differ by less than float32 rounding, which
    this float64 forward pass settles its own way. The log-probabilities of the drawn
    actions are the policy's (``Policy.log_prob``, one torch pass over the whole batch
    afterwards).
    """

    def __init__(self, policy: Policy, rms: RunningMeanStd) -> None:
        layers = [(layer.weight.detach().double().numpy(), layer.bias.detach().double().numpy())
                  for layer in mlp_linears(policy.net)]
        self.discrete = policy.discrete
        self.dtype = next(policy.parameters()).dtype
        self._np_dtype = torch.empty(0, dtype=self.dtype).numpy().dtype
        self._net = NumpyPolicy(layers, policy.activation, rms.mean.copy(), rms.var.copy(), {},
                                obs_clip=rms.clip)
        self._std = None if self.discrete else policy.log_std.detach().double().exp().numpy()

    def sample(self, obs: np.ndarray, generator: Generators) -> np.ndarray:
        """Return one action per row of the raw observations ``obs`` (n, obs_dim).

        int64 indices (categorical) or (n, action_dim) arrays in the policy's dtype.
        """
        out = self._net.forward(obs)
        if self.discrete:
            race = self._draw(_exponential, out.shape, self.dtype, generator)
            with np.errstate(divide='ignore', invalid='ignore'):  # e_i = 0, as in torch
                return np.argmax(np.exp(out - out.max(axis=-1, keepdims=True)) / race,
                                 axis=-1)
        noise = self._draw(torch.randn, out.shape, self.dtype, generator)
        return (out + self._std * noise).astype(self._np_dtype)

    @staticmethod
    def _draw(draw, shape: Tuple[int, ...], dtype: torch.dtype,
              generator: Generators) -> np.ndarray:
        """``draw(shape)`` from one generator, or row ``i`` from ``generator[i]`` alone."""
        if not isinstance(generator, (list, tuple)):
            return draw(shape, generator=generator, dtype=dtype).numpy().astype(np.float64)
        if len(generator) != shape[0]:
            raise ValueError(f'one generator per row: got {len(generator)} for {shape[0]} '
                             f'rows')
        return np.concatenate([draw((1,) + tuple(shape[1:]), generator=g, dtype=dtype).numpy()
                               for g in generator]).astype(np.float64)


def _exponential(shape: Tuple[int, ...], generator: Optional[torch.Generator],
                 dtype: torch.dtype) -> torch.Tensor:
    """Exp(1) draws, as ``torch.multinomial`` makes them for one sample per row."""
    return torch.empty(shape, dtype=dtype).exponential_(generator=generator)


def collect_steps(vec: Any, obs: np.ndarray, episode_return: np.ndarray, policy: Policy,
                  rms: RunningMeanStd, steps_per_env: int,
                  generator: Generators) -> Steps:
    """Step the envs of ``vec`` (standing at ``obs``) ``steps_per_env`` times with ``policy``.

    One batched forward pass per step for all envs, in numpy (:class:`ActionSampler`);
    actions from ``generator``, or from ``generator[i]`` for env ``i``. ``episode_return`` is
    not modified (the result has the new one).
    """
    n = vec.num_envs
    sampler = ActionSampler(policy, rms)
    spec = vec.spec
    space = spec.action_space
    discrete = hasattr(space, 'n')
    raw = np.zeros((steps_per_env, n) + obs.shape[1:])
    raw_next = np.zeros_like(raw)
    rewards = np.zeros((steps_per_env, n))
    term = np.zeros((steps_per_env, n), dtype=bool)
    trunc = np.zeros((steps_per_env, n), dtype=bool)
    succeeded = np.zeros((steps_per_env, n), dtype=bool)
    reports_success = False
    acts = []
    ended: List[Tuple[int, int, float]] = []
    successes: List[Tuple[int, int, float]] = []
    collisions: List[Tuple[int, int, float]] = []
    episode_return = np.array(episode_return, dtype=np.float64)
    for t in range(steps_per_env):
        raw[t] = obs
        a = sampler.sample(obs, generator)
        acts.append(a)
        step = vec.step(a if discrete else np.clip(a, space.low, space.high))
        rewards[t], term[t], trunc[t] = step.reward, step.terminated, step.truncated
        raw_next[t] = step.obs
        episode_return += step.reward
        for i in np.flatnonzero(step.terminated | step.truncated):
            i = int(i)
            info = step.infos[i]
            ended.append((t, i, float(episode_return[i])))
            if 'is_success' in info:
                reports_success = True
                successes.append((t, i, float(info['is_success'])))
                succeeded[t, i] = bool(step.terminated[i] and info['is_success'])
            if 'collision' in info:
                collisions.append((t, i, float(bool(info['collision']))))
            episode_return[i] = 0.0
        obs = step.next_obs
    return Steps(raw, raw_next, np.stack(acts), rewards, term, trunc, succeeded,
                 reports_success, ended, successes, collisions, obs, episode_return)


def env_seeds(generator: torch.Generator, count: int) -> List[int]:
    """Seeds of ``count`` per-env action streams, drawn from ``generator``."""
    return [int(s) for s in torch.randint(0, 2 ** 62, (count,), generator=generator)]


def policy_blob(policy: Policy) -> Dict[str, Any]:
    """Return the policy as plain data (architecture, parameters) for a worker process."""
    return {'args': (policy.obs_dim, policy.action_dim, policy.discrete, tuple(policy.hidden),
                     policy.activation),
            'state': {k: v.detach().numpy().copy() for k, v in policy.state_dict().items()}}


def policy_from_blob(blob: Dict[str, Any]) -> Policy:
    """Rebuild :func:`policy_blob`'s policy: the same parameters, bit for bit."""
    policy = Policy(*blob['args'])
    state = {k: torch.from_numpy(v) for k, v in blob['state'].items()}
    policy = policy.to(next(iter(state.values())).dtype)
    policy.load_state_dict(state)
    return policy


def collect_share(vec: Any, arg: Tuple[Any, ...]) -> Steps:
    """Collect one share of the batch (the ``collect`` command of an env worker).

    ``arg``: (policy blob, (rms mean, rms var, rms clip), steps per env, the share's env
    seeds, its envs' observations, their episode returns).
    """
    blob, (mean, var, clip), steps_per_env, seeds, obs, episode_return = arg
    rms = RunningMeanStd(len(mean), clip)
    rms.mean, rms.var = np.asarray(mean, dtype=np.float64), np.asarray(var, dtype=np.float64)
    generators = [torch.Generator().manual_seed(int(s)) for s in seeds]
    return collect_steps(vec, np.asarray(obs), episode_return, policy_from_blob(blob), rms,
                         steps_per_env, generators)


def merge_steps(parts: Sequence[Steps], starts: Sequence[int]) -> Steps:
    """One :class:`Steps` from shares of the envs (share ``p``'s envs start at ``starts[p]``).

    Arrays are joined along the env axis; ended episodes are listed by step, then env, as
    if all envs had been stepped together.
    """
    def joined(field: str) -> np.ndarray:
        return np.concatenate([getattr(p, field) for p in parts], axis=1)

    def events(field: str) -> List[Tuple[int, int, float]]:
        return sorted((t, start + i, v) for p, start in zip(parts, starts)
                      for t, i, v in getattr(p, field))

    return Steps(joined('raw_obs'), joined('raw_next_obs'), joined('actions'),
                 joined('rewards'), joined('terminated'),
                 joined('truncated'), joined('succeeded'),
                 any(p.reports_success for p in parts), events('ended'), events('successes'),
                 events('collisions'), np.concatenate([p.obs for p in parts]),
                 np.concatenate([p.episode_return for p in parts]))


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
    multiprocessing context of the workers. ``collect_in_workers`` (with ``workers``): each
    share collects its whole part of a batch (see the module docstring).

    Episodes run on across :meth:`collect` calls until :meth:`reseed` (the trainer reseeds
    before every batch: fresh episodes). :attr:`spec` describes the env (spaces, the robot
    envs' action table and observation names).
    """

    def __init__(self, env_id: str, kwargs: Dict[str, Any], num_envs: int, seed: int,
                 concurrent: bool = True, workers: int = 0, context: Any = None,
                 collect_in_workers: bool = False) -> None:
        if workers and uses_ros(env_id, kwargs):
            LOG.info('env.workers%s ignored for %s: ROS envs step concurrently in this '
                     'process', ' and env.collect_in_workers' if collect_in_workers else '',
                     env_id)
            workers, collect_in_workers = 0, False
        if collect_in_workers and not workers:
            raise ValueError('collect_in_workers needs workers >= 1 (the processes that '
                             'collect the shares)')
        self.workers = int(workers)
        #: Each share of the envs collects its whole part of a batch, with its own copy of
        #: the policy and one action stream per env (see :meth:`collect`).
        self.collect_in_workers = bool(collect_in_workers)
        self.vec: Any = (SubprocessEnvs(env_id, kwargs, num_envs, self.workers, context,
                                        handlers={'collect': collect_share})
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
        #: Per env: its episode runs on past the last :meth:`collect` (cut by the batch).
        self.running = np.zeros(self.num_envs, dtype=bool)

    def finish_episodes(self, policy: Policy, rms: RunningMeanStd, generator: torch.Generator,
                        max_steps: int, chunk: int = 16) -> Tuple[List[float], int]:
        """Step on until every episode the last :meth:`collect` cut has ended.

        Returns (their whole returns, in the order they ended, and the env steps this took:
        every env steps, ``chunk`` steps at a time). The steps train nothing; an env whose
        episode ended at the cut starts a new one that is not counted. Episodes still
        running after ``max_steps`` per env stay uncounted (a warning says how many).
        """
        pending = self.running.copy()
        returns: List[float] = []
        taken = 0
        while pending.any() and taken < max_steps:
            steps = collect_steps(self.vec, self.obs, self.episode_return, policy, rms,
                                  min(chunk, max_steps - taken), generator)
            self.obs, self.episode_return = steps.obs, steps.episode_return
            taken += steps.rewards.shape[0]
            for _, i, value in steps.ended:
                if pending[i]:
                    returns.append(value)
                    pending[i] = False
        if pending.any():
            LOG.warning('%d episodes cut by the batch did not end within %d more steps; '
                        'their returns are not counted', int(pending.sum()), max_steps)
        self.running[:] = False
        return returns, taken * self.num_envs

    def collect(self, policy: Policy, rms: RunningMeanStd, steps_per_env: int,
                generator: torch.Generator) -> Tuple[Batch, List[float], Dict[str, float]]:
        """Step every env ``steps_per_env`` times with ``policy``; return the batch.

        Actions are drawn from ``generator`` (with ``collect_in_workers``: from one stream
        per env, each seeded from ``generator``). Returns (batch, the returns of the episodes
        that ended in it, in the order they ended, env order within a step, and the
        training success/collision rates of those episodes: NaN when none ended or the env
        does not report them).

        The batch's ``next_obs`` is the step's own observation (the final one of an episode
        that ended, which GAE bootstraps from on truncation); ``terminated`` and
        ``truncated`` stay apart, and the last step is marked truncated where it did not
        terminate (the batch is cut there).
        """
        if self.collect_in_workers:
            steps = self._collect_shares(policy, rms, steps_per_env, generator)
        else:
            steps = collect_steps(self.vec, self.obs, self.episode_return, policy, rms,
                                  steps_per_env, generator)
        self.obs, self.episode_return = steps.obs, steps.episode_return
        self.running = ~(steps.terminated[-1] | steps.truncated[-1])
        dtype = next(policy.parameters()).dtype
        # The rollout is cut after steps_per_env: GAE bootstraps there (like truncation).
        trunc = steps.truncated.copy()
        trunc[-1] |= ~steps.terminated[-1]
        obs = torch.as_tensor(rms.normalize(steps.raw_obs), dtype=dtype)
        actions = torch.as_tensor(steps.actions)
        with torch.no_grad():  # one pass over the batch: the update's own numbers
            log_probs = policy.log_prob(obs, actions)
        batch = Batch(
            obs=obs,
            next_obs=torch.as_tensor(rms.normalize(steps.raw_next_obs), dtype=dtype),
            raw_obs=steps.raw_obs,
            actions=actions,
            log_probs=log_probs,
            rewards=torch.as_tensor(steps.rewards, dtype=dtype),
            terminated=torch.as_tensor(steps.terminated), truncated=torch.as_tensor(trunc),
            succeeded=torch.as_tensor(steps.succeeded) if steps.reports_success else None)
        successes, collisions = [e[2] for e in steps.successes], [e[2] for e in steps.collisions]
        extra = {'train_success_rate': float(np.mean(successes)) if successes else math.nan,
                 'train_collision_rate': float(np.mean(collisions)) if collisions else math.nan}
        return batch, [e[2] for e in steps.ended], extra

    def _collect_shares(self, policy: Policy, rms: RunningMeanStd, steps_per_env: int,
                        generator: torch.Generator) -> 'Steps':
        """Each share of the envs collects its whole part of the batch, the workers' at once."""
        vec = self.vec
        seeds = env_seeds(generator, self.num_envs)
        bounds = vec.bounds
        shares = [(lo, hi) for lo, hi in zip(bounds[:-1], bounds[1:])]
        blob = policy_blob(policy)
        args = [(blob, (rms.mean, rms.var, rms.clip), steps_per_env, seeds[lo:hi],
                 self.obs[lo:hi], self.episode_return[lo:hi]) for lo, hi in shares]
        parts = vec.call_shares('collect', args)
        if vec.local is None:
            shares = shares[1:]
        return merge_steps(parts, [lo for lo, _ in shares])

    def close(self) -> None:
        """Close the envs (and their workers); idempotent."""
        self.vec.close()
