"""Evaluation: seeded episodes of a policy on an env, one row per episode, and their summary.

The one evaluation loop: the trainer (every ``train.eval_every`` iterations; metrics.csv takes
the summary with an ``eval_`` prefix: ``eval_return``, ``eval_success_rate``...), ``logo
eval`` and ``python -m logo_agent.experiments.ship`` call :func:`evaluate`, the pipeline's
evaluation stage :func:`evaluate_side_by_side` (the same episodes several at a time, on the
robots of one PyBullet world, for the same rows); all summarise the rows with
:func:`summarize`.

Episode ``i`` resets with seed ``seed + i``. Actions (``actions``):

- ``'argmax'``: the deterministic action (argmax index, or the mean of a Gaussian), what the
  policy node does for a policy stamped ``argmax`` (or without a stamp);
- ``'sample'``: drawn from the policy's distribution, as during training. Episode ``i`` draws
  from its own generator seeded with ``(seed, i)``: its draws do not depend on how long the
  episodes before it were.

Box actions are clipped to the env's action space before they are stepped.

An episode row (:data:`ROW_KEYS`), None where the env's ``info`` does not give it:

==================  ===========================================================================
``return``          sum of the env's rewards
``length``          steps
``success``         ``info['is_success']`` at the end
``collision``       ``info['collision']`` at the end
``time_to_goal``    steps x the task's control period [s], successful episodes of robot envs
``path_length``     summed displacement of ``info['pose']`` from the task's start pose [m]
``straight_line``   distance from the start pose to ``info['waypoint']`` [m]
==================  ===========================================================================

:class:`EvaluationWorker` runs :func:`evaluate` in a worker process on its own env (the
trainer's ``train.eval_worker``: iteration k is evaluated while k+1 collects and updates). It
evaluates a copy of the policy and normaliser taken when the job is submitted, on an env made
from the same id and kwargs and reset with the same seeds, so its rows are those of
:func:`evaluate` in this process (tested).

The summary (:data:`SUMMARY_KEYS`): ``episodes``, ``return`` (mean) and ``return_std``,
``length`` (mean), ``success_rate``, ``collision_rate``, and over successful episodes only
``time_to_goal`` (mean), ``time_to_goal_p90``, ``path_length`` (mean) and ``path_ratio`` (mean
of path length / straight-line distance); NaN where no episode gives the value.
"""
import math
import pickle
import threading
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

from logo_agent.core.inference import NumpyPolicy
from logo_agent.core.policies import RunningMeanStd
from logo_agent.envs.vector import (
    check_env_id, EnvWorkerError, InProcessEnvs, make_env, one_line, receive, serve,
    stop_workers, worker_context,
)
import numpy as np
import torch


ROW_KEYS = ('return', 'length', 'success', 'collision', 'time_to_goal', 'path_length',
            'straight_line')
SUMMARY_KEYS = ('episodes', 'return', 'return_std', 'length', 'success_rate',
                'collision_rate', 'time_to_goal', 'time_to_goal_p90', 'path_length',
                'path_ratio')
ACTIONS = ('argmax', 'sample')
#: What the workers' fork server imports once (torch and this module: fast worker starts).
PRELOAD = ('logo_agent.training.evaluation',)


def _torch_seed(seed: int, episode: int) -> int:
    return int(np.random.default_rng((seed, episode)).integers(2 ** 62))


class _Episode:
    """One evaluation episode in progress: its actor, its sums, and the row it ends with."""

    def __init__(self, runner: '_Runner', env: Any, ep: int) -> None:
        self.runner, self.ep = runner, ep
        self.obs, self.info = env.reset(seed=runner.seed + ep)
        self.rng = self.generator = None
        if runner.actions == 'sample':
            if runner.numpy_policy:
                self.rng = np.random.default_rng((runner.seed, ep))
            else:
                self.generator = torch.Generator().manual_seed(_torch_seed(runner.seed, ep))
        self.total, self.steps, self.length, self.last = 0.0, 0, 0.0, runner.start

    def action(self) -> Any:
        """Return the env action for the current observation (this episode's stream draws it)."""
        r, obs = self.runner, self.obs
        if r.numpy_policy:
            a = r.policy.act(obs) if self.rng is None else r.policy.sample(obs, self.rng)
        else:
            x = torch.as_tensor(r.rms.normalize(obs), dtype=r.dtype).unsqueeze(0)
            with torch.no_grad():
                a = (r.policy.mean_action(x) if self.generator is None
                     else r.policy.sample(x, generator=self.generator))[0].numpy()
        return int(a) if r.discrete else np.clip(a, r.space.low, r.space.high)

    def record(self, obs: np.ndarray, reward: float, terminated: bool, truncated: bool,
               info: Dict[str, Any]) -> bool:
        """Take in one step's outcome; return whether the episode ended."""
        self.obs, self.info = obs, info
        self.total += float(reward)
        self.steps += 1
        if 'pose' in info and self.last is not None:
            pose = np.asarray(info['pose'][:2], dtype=float)
            self.length += float(np.hypot(*(pose - self.last)))
            self.last = pose
        return bool(terminated or truncated)

    def row(self) -> Dict[str, Any]:
        r, info, steps = self.runner, self.info, self.steps
        success = bool(info['is_success']) if 'is_success' in info else None
        robot = r.period is not None and 'pose' in info
        straight = None
        if robot and 'waypoint' in info:
            straight = float(np.hypot(*(np.asarray(info['waypoint'], dtype=float)[:2]
                                        - r.start)))
        return {
            'return': self.total, 'length': steps, 'success': success,
            'collision': bool(info['collision']) if 'collision' in info else None,
            'time_to_goal': info.get('steps', steps) * r.period if robot and success else None,
            'path_length': self.length if robot else None, 'straight_line': straight,
        }


class _Runner:
    """What every episode of one evaluation shares: the policy, the actions, the task."""

    def __init__(self, policy: Any, env: Any, seed: int, rms: Optional[RunningMeanStd],
                 actions: str) -> None:
        if actions not in ACTIONS:
            raise ValueError(f"actions must be 'argmax' or 'sample', got {actions!r}")
        self.numpy_policy = isinstance(policy, NumpyPolicy)
        if self.numpy_policy == (rms is not None):
            raise ValueError('evaluate: a torch Policy needs its normaliser rms, a NumpyPolicy '
                             'takes none')
        self.policy, self.rms, self.seed, self.actions = policy, rms, seed, actions
        self.space = env.action_space
        self.discrete = hasattr(self.space, 'n')
        self.dtype = None if self.numpy_policy else next(policy.parameters()).dtype
        task = getattr(env.unwrapped, 'task', None)
        self.period = task.config.control_period if task is not None else None
        self.start = (np.asarray(task.config.start_pose[:2], dtype=float) if task is not None
                      else None)


def evaluate(policy: Any, env: Any, episodes: int, seed: int,
             rms: Optional[RunningMeanStd] = None, actions: str = 'argmax'
             ) -> List[Dict[str, Any]]:
    """Run ``episodes`` episodes of ``policy`` on ``env``; return one row per episode.

    ``policy`` is a torch :class:`~logo_agent.core.policies.Policy` with its observation
    normaliser ``rms`` (a trainer's), or a :class:`~logo_agent.core.inference.NumpyPolicy`
    (which normalises by itself; ``rms`` must then be None). See the module docstring for
    the seeds, ``actions`` and the row's keys.
    """
    runner = _Runner(policy, env, seed, rms, actions)
    rows = []
    for ep in range(episodes):
        episode = _Episode(runner, env, ep)
        while not episode.record(*env.step(episode.action())):
            pass
        rows.append(episode.row())
    return rows


def evaluate_side_by_side(policy: Any, envs: InProcessEnvs, episodes: int, seed: int,
                          rms: Optional[RunningMeanStd] = None, actions: str = 'argmax'
                          ) -> List[Dict[str, Any]]:
    """:func:`evaluate`'s rows, the episodes run side by side on the robots of ``envs``.

    ``envs``: :class:`~logo_agent.envs.vector.InProcessEnvs` of one env id. Robot envs on
    PyBullet share one physics world there, where a robot's physics step costs about half
    of one alone in a world of its own, and each robot moves exactly as alone. Each robot
    runs the next episode not yet started whenever its own ends; episode ``i`` still resets
    with seed ``seed + i`` and (``sample``) draws from its own generator, so the rows are
    :func:`evaluate`'s, in episode order (tested bit for bit). A robot with no episode left
    keeps stepping with action 0 while the others finish (those steps count nowhere).
    """
    if not 1 <= envs.num_envs <= episodes:
        raise ValueError(f'evaluate_side_by_side: {envs.num_envs} envs for {episodes} '
                         'episodes (make at most one env per episode)')
    runner = _Runner(policy, envs.envs[0], seed, rms, actions)
    rows: Dict[int, Dict[str, Any]] = {}
    slots: List[Optional[_Episode]] = [_Episode(runner, env, i)
                                       for i, env in enumerate(envs.envs)]
    started = len(slots)
    idle = 0 if runner.discrete else np.zeros(runner.space.shape, dtype=runner.space.dtype)
    while any(slot is not None for slot in slots):
        acts = [idle if slot is None else slot.action() for slot in slots]
        for i, outcome in enumerate(envs.step_without_reset(acts)):
            slot = slots[i]
            if slot is None or not slot.record(*outcome):
                continue
            rows[slot.ep] = slot.row()
            slots[i] = None
            if started < episodes:
                slots[i] = _Episode(runner, envs.envs[i], started)
                started += 1
    return [rows[ep] for ep in range(episodes)]


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if len(values) else math.nan


def summarize(rows: Sequence[Dict[str, Any]], prefix: str = '') -> Dict[str, float]:
    """Summarise :func:`evaluate`'s rows (:data:`SUMMARY_KEYS`, each with ``prefix``)."""
    def present(key: str, of: Sequence[Dict[str, Any]] = rows) -> List[float]:
        return [float(r[key]) for r in of if r.get(key) is not None]

    returns = present('return')
    ok = [r for r in rows if r.get('success')]
    times = present('time_to_goal', ok)
    ratios = [r['path_length'] / max(r['straight_line'], 1e-6) for r in ok
              if r.get('path_length') is not None and r.get('straight_line') is not None]
    out = {
        'episodes': len(rows),
        'return': _mean(returns),
        'return_std': float(np.std(returns)) if returns else math.nan,
        'length': _mean(present('length')),
        'success_rate': _mean(present('success')),
        'collision_rate': _mean(present('collision')),
        'time_to_goal': _mean(times),
        'time_to_goal_p90': float(np.percentile(times, 90)) if times else math.nan,
        'path_length': _mean(present('path_length', ok)),
        'path_ratio': _mean(ratios),
    }
    return {prefix + k: v for k, v in out.items()}


def _evaluation_worker(conn: Any, env_id: str, kwargs: Optional[Dict[str, Any]]) -> None:
    """Run an evaluation worker: make the env, then evaluate each job's policy on it."""
    torch.set_num_threads(1)

    def run_job(env: Any, data: bytes):
        # Pickled by this package's own parent process (a policy copy), not a user file.
        job, policy, rms, episodes, seed, actions = pickle.loads(data)
        t = time.perf_counter()
        rows = evaluate(policy, env, episodes, seed, rms, actions)
        return job, rows, time.perf_counter() - t

    serve(conn, lambda: make_env(env_id, kwargs), {'evaluate': run_job}, hello=lambda env: None)


class EvaluationWorker:
    """:func:`evaluate` in a worker process, on an env made from ``env_id`` and ``kwargs``.

    ``submit(policy, rms, episodes, seed)`` sends a copy of the policy and its normaliser
    and returns a job number at once; ``result(job)`` waits for that job's rows (jobs run
    in the order submitted; the rows of jobs submitted before it and never asked for are
    dropped). :meth:`discard` forgets every job in flight. A worker that dies, or whose env
    raises, raises :class:`~logo_agent.envs.vector.EnvWorkerError` (one line naming the
    env). ``context``: a multiprocessing context (default: the env workers' fork server).
    """

    def __init__(self, env_id: str, kwargs: Optional[Dict[str, Any]] = None,
                 context: Any = None) -> None:
        check_env_id(env_id)
        self.env_id = env_id
        self.process: Any = None
        self._conn: Any = None
        self._jobs = 0
        self._done = 0  # jobs whose reply was read
        self._ready = False
        self._failed: Optional[BaseException] = None
        # The start (the fork server's first start imports torch) and the worker making its
        # env overlap whatever the caller does next; the first use waits for them.
        self._starting: Optional[threading.Thread] = threading.Thread(
            target=self._start, args=(context or worker_context(PRELOAD), kwargs),
            name='evaluation-worker-start', daemon=True)
        self._starting.start()

    def _start(self, ctx: Any, kwargs: Optional[Dict[str, Any]]) -> None:
        try:
            conn, child = ctx.Pipe()
            process = ctx.Process(target=_evaluation_worker, args=(child, self.env_id, kwargs),
                                  name='evaluation-worker', daemon=True)
            process.start()
            child.close()  # the worker holds the only other end: its death is our EOF
            self._conn, self.process = conn, process
        except BaseException as exc:  # noqa: BLE001 - raised by the first use
            self._failed = exc

    def _wait_started(self) -> None:
        if self._starting is not None:
            self._starting.join()
            self._starting = None
        if self._failed is not None:
            raise EnvWorkerError(f'{self.env_id}: evaluation worker did not start: '
                                 f'{one_line(self._failed)}')
        if not self._ready:
            self._ready = True
            self._receive()  # the worker made its env (or raises what making it raised)

    @property
    def pid(self) -> int:
        """The worker's process id (once it started)."""
        self._wait_started()
        return self.process.pid

    def _receive(self) -> Any:
        return receive(self._conn, self.process,
                       f'{self.env_id}: evaluation worker (pid {self.process.pid})')

    def submit(self, policy: Any, rms: Optional[RunningMeanStd], episodes: int, seed: int,
               actions: str = 'argmax') -> int:
        """Queue an evaluation of (a copy of) ``policy``; return its job number."""
        if actions not in ACTIONS:
            raise ValueError(f"actions must be 'argmax' or 'sample', got {actions!r}")
        self._wait_started()
        job = self._jobs + 1  # counted once sent: result() must never wait for a lost job
        # Plain pickle: a copy of the tensors (multiprocessing's own pickler would share
        # their memory with the worker, and the policy changes while the job runs).
        data = pickle.dumps((job, policy, rms, int(episodes), int(seed), actions))
        try:
            self._conn.send(('evaluate', data))
        except (OSError, ValueError):
            self.process.join(1.0)
            raise EnvWorkerError(f'{self.env_id}: evaluation worker (pid {self.process.pid}) '
                                 f'died (exit code {self.process.exitcode})') from None
        self._jobs = job
        return job

    def result(self, job: int) -> Tuple[List[Dict[str, Any]], float]:
        """Wait for job ``job``; return its rows (those of :func:`evaluate`) and its seconds."""
        if not self._done < job <= self._jobs:
            raise ValueError(f'evaluation job {job} is not in flight')
        self._wait_started()
        while True:
            done, rows, seconds = self._receive()
            self._done = done
            if done == job:
                return rows, seconds

    def discard(self) -> None:
        """Drop every job in flight (their rows are read and thrown away)."""
        if self._done < self._jobs:
            self._wait_started()
        while self._done < self._jobs:
            self._done = self._receive()[0]

    def close(self) -> None:
        """Stop the worker (it closes its env); idempotent."""
        if self._starting is not None:
            self._starting.join()
            self._starting = None
        if self.process is not None:
            stop_workers([self._conn], [self.process])
            self.process = None


def for_json(summary: Dict[str, Any]) -> Dict[str, Any]:
    """Return ``summary`` with NaN figures as None (JSON has no NaN: they print as null)."""
    return {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in summary.items()}
