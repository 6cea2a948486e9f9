"""Training loop: the LOGO/baseline update per iteration, evaluation, checkpoints.

The rollouts are :class:`~logo_agent.training.rollout.VectorRollout`; the files a run leaves
(config.yaml, metrics.csv, the learning curve, TensorBoard events) are
:class:`~logo_agent.training.rundir.RunDir`'s. Checkpoints go to ``<run_dir>/checkpoints/``.
``Trainer(cfg, run_dir, resume=True)`` continues a run from ``checkpoints/latest.pt`` (the
metrics rows after that checkpoint are dropped; the envs are re-seeded from the seed and the
iteration, so a resumed run is not bit-identical).

Evaluation with ``train.eval_worker: true``: iteration k's policy is copied to an
evaluation worker process, and while it is evaluated iteration k + 1 collects and updates;
then row k (with its evaluation) and k's checkpoints are written, from the copy of the state
taken when k's update finished. metrics.csv, checkpoints and the evaluation numbers are those
of evaluating between iterations (tested); only the time columns differ (``wall_time`` is the
run's time when the row's update finished, ``eval_time`` the worker's). ROS envs always
evaluate between iterations: the robot that is evaluated is one the rollout drives.

Driving a trainer (what ``logo train`` and the learner node do)::

    trainer = Trainer(cfg, run_dir)
    trainer.run(should_stop=stop_event.is_set, on_iteration=publish)  # or, by hand:
    while not trainer.finished:
        row = trainer.iterate()          # one iteration; its metrics.csv row (the next
                                         # one may be updated already, its evaluation running)
    trainer.settle()                     # complete an iteration in flight (stop early)
    trainer.save_checkpoint('latest')    # checkpoints/latest.pt, with the state to resume
    trainer.restore()                    # back to checkpoints/latest.pt (e.g. a robot was lost)
"""
from copy import deepcopy
import dataclasses
import logging
import math
import os
import time
from typing import Any, Callable, Dict, List, NamedTuple, Optional

from logo_agent.algo.guidance import BehaviorPolicyCost, Projection
from logo_agent.algo.logo import ALGORITHMS, Collected, Learner
from logo_agent.core.checkpoint import (
    action_spec_from_space, CheckpointError, load_checkpoint, make_meta,
    policy_from_checkpoint, save_checkpoint,
)
from logo_agent.core.config import ConfigError, ExperimentConfig, to_dict
from logo_agent.core.demos import load_demonstration_set
from logo_agent.core.policies import RunningMeanStd
from logo_agent.envs.vector import EnvWorkerError, uses_ros, worker_context
from logo_agent.training.evaluation import evaluate, EvaluationWorker, PRELOAD, summarize
from logo_agent.training.rollout import make_env, VectorRollout
from logo_agent.training.rundir import RunDir, TrainError
import numpy as np
import torch
from tqdm import tqdm


LOG = logging.getLogger(__name__)

#: Seed strides of the training batches. Iteration k's n-th collection (n = 0: pi_k's batch;
#: n = 1: a second batch of the iteration, such as the guidance step's with ``guidance.batch:
#: fresh``) resets env i
#: with ``train.seed + ITERATION_SEED_STRIDE * k + COLLECTION_SEED_STRIDE * n + i``. Both are
#: primes (the 1000th and the 10000th), so no two batches of a run start an env from the same
#: seed (two iterations' seeds lie 7919 apart, an iteration's two collections at least 1782
#: apart modulo 7919: more than any env count), and a resumed run re-seeds as it would have.
ITERATION_SEED_STRIDE = 7919
COLLECTION_SEED_STRIDE = 104729
#: Evaluation episode j resets with ``train.seed + EVAL_SEED_OFFSET + j``, in every
#: evaluation of a run (so each compares the policies on the same episodes); no training
#: batch starts an env from these seeds for fewer than 2900 evaluation episodes (between the
#: batches of iterations 12 and 13).
EVAL_SEED_OFFSET = 100000

#: ``train.finish_episodes`` steps on at most this many batches' lengths per env.
FINISH_LIMIT = 10
#: The algorithms whose guidance or reward comes from the discriminator B.
DISCRIMINATOR_ALGORITHMS = ('logo', 'gail', 'pofd')


class _State(NamedTuple):
    """What a checkpoint of the trainer records (live objects or copies of them)."""

    policy: Any
    obs_rms: RunningMeanStd
    learner: Dict[str, Any]
    generator: torch.Tensor
    wall: Optional[float] = None


@dataclasses.dataclass
class _Pending:
    """An iteration whose update is done, before its row is written."""

    k: int
    row: Dict[str, Any]
    env_steps: int
    job: Optional[int] = None           # the evaluation worker's job
    state: Optional[_State] = None      # a copy of the state after it (with a job)
    wall: Optional[float] = None        # the run's wall time when its update finished
    summary: Optional[Dict[str, float]] = None
    eval_time: float = math.nan


def load_guidance(cfg: ExperimentConfig, obs_dim: int, action_space, learner_kwargs: dict
                  ) -> None:
    """Fill ``behavior`` or ``demonstrations`` of ``learner_kwargs`` from ``cfg.guidance``."""
    g = cfg.guidance
    proj = Projection(g.projection, obs_dim)
    if g.type == 'policy' and g.checkpoint.endswith('.zip'):  # an SB3 model.zip
        # lazy: stable_baselines3 (0.8 s to import) only for an SB3 pi_b
        from logo_agent.core.sb3_policy import load_sb3_behavior, SB3PolicyError
        try:
            behavior, brms = load_sb3_behavior(g.checkpoint, proj.dim, action_space)
        except SB3PolicyError as exc:
            raise ConfigError(f'guidance.checkpoint: {exc}') from None
        learner_kwargs['behavior'] = BehaviorPolicyCost(behavior, brms, proj)
    elif g.type == 'policy':
        try:
            obj = load_checkpoint(g.checkpoint, expect_obs_dim=proj.dim,
                                  expect_action=action_space)
        except CheckpointError as exc:
            raise ConfigError(f'guidance.checkpoint: {exc}') from None
        behavior, brms = policy_from_checkpoint(obj)
        learner_kwargs['behavior'] = BehaviorPolicyCost(behavior, brms, proj)
    elif g.type == 'demonstrations':
        try:
            obs, actions, terminals = load_demonstration_set(
                g.path, obs_columns=g.demo_obs_columns, max_samples=g.max_demos,
                episodes=g.demo_episodes, task=cfg.env.task)
        except ValueError as exc:
            raise ConfigError(f'guidance.path: {exc}') from None
        if obs.shape[1] == obs_dim and proj.dim != obs_dim:
            obs = proj(obs)
        if obs.shape[1] != proj.dim:
            raise ConfigError(f'guidance.path: demonstrations have {obs.shape[1]} observation '
                              f'columns, the projection keeps {proj.dim} of {obs_dim}; set '
                              'guidance.projection or guidance.demo_obs_columns')
        if hasattr(action_space, 'n'):
            actions = actions.reshape(-1).astype(np.int64)
            if actions.min() < 0 or actions.max() >= action_space.n:
                raise ConfigError(f'guidance.path: demonstration actions outside '
                                  f'0..{action_space.n - 1}')
        else:
            actions = actions.reshape(actions.shape[0], -1).astype(np.float64)
            if actions.shape[1] != action_space.shape[0]:
                raise ConfigError(f'guidance.path: demonstration actions have '
                                  f'{actions.shape[1]} dims, the env {action_space.shape[0]}')
        uses_b = cfg.algorithm.name in DISCRIMINATOR_ALGORITHMS
        if g.absorbing and terminals is None and uses_b:
            raise ConfigError(f'guidance.absorbing: {g.path} carries no episode ends (an .npz '
                              'needs a boolean `terminals` array, True where an episode '
                              'terminated); add it or set guidance.absorbing false')
        learner_kwargs['demonstrations'] = (obs, actions, terminals)


class Trainer:
    """Runs ``cfg`` in ``run_dir`` (created, or resumed when ``resume``).

    Public API: :meth:`run` (the whole run, or until ``should_stop``), :meth:`iterate` (one
    iteration), :meth:`save_checkpoint`, :meth:`restore` (back to checkpoints/latest.pt),
    :attr:`finished`, :attr:`iteration` (iterations done), :attr:`checkpoint_iteration`
    (iterations in checkpoints/latest.pt), :attr:`interrupted_iteration`, :attr:`last_eval`.
    """

    def __init__(self, cfg: ExperimentConfig, run_dir: str, resume: bool = False) -> None:
        self.cfg = cfg
        #: The run directory (a path-like object that also writes the run's files).
        self.run_dir = RunDir(run_dir)
        self.ckpt_dir = os.path.join(self.run_dir.path, 'checkpoints')
        latest = os.path.join(self.ckpt_dir, 'latest.pt')
        if resume and not os.path.isfile(latest):
            raise TrainError(f'{self.run_dir}: nothing to resume (no checkpoints/latest.pt)')
        if not resume and os.path.isfile(latest):
            raise TrainError(f'{self.run_dir}: already holds a run; pass --resume to continue '
                             'it or choose another --run-dir')
        os.makedirs(self.ckpt_dir, exist_ok=True)
        if resume:  # temporary files of checkpoint writes a kill interrupted
            for name in os.listdir(self.ckpt_dir):
                if name.startswith('.tmp-'):
                    os.unlink(os.path.join(self.ckpt_dir, name))
        tr = cfg.train
        self.steps_per_env = max(1, tr.batch_size // cfg.env.num_envs)
        eval_id = cfg.env.eval_id or cfg.env.id
        eval_kwargs = cfg.env.eval_kwargs if cfg.env.eval_id else cfg.env.kwargs
        # Workers fork from one server that has the evaluation code (and torch) imported.
        context = worker_context(PRELOAD)
        try:
            self.rollout = VectorRollout(cfg.env.id, cfg.env.kwargs, cfg.env.num_envs, tr.seed,
                                         workers=cfg.env.workers, context=context,
                                         collect_in_workers=cfg.env.collect_in_workers)
        except EnvWorkerError as exc:
            raise TrainError(str(exc)) from None
        #: In-process evaluation env (serial evaluation), or None with an evaluation worker.
        self.eval_env: Optional[Any] = None
        #: The evaluation worker (``train.eval_worker``), or None.
        self.evaluator: Optional[EvaluationWorker] = None
        self.writer = None
        try:
            if tr.eval_worker and uses_ros(eval_id, eval_kwargs):
                LOG.info('train.eval_worker ignored for %s: a ROS robot is evaluated between '
                         'iterations, never while the rollout drives it', eval_id)
            elif tr.eval_worker:
                self.evaluator = EvaluationWorker(eval_id, eval_kwargs, context)
            if self.evaluator is None:
                self.eval_env = make_env(eval_id, eval_kwargs)
            self._setup(cfg, resume, latest)
        except EnvWorkerError as exc:
            self.close()
            raise TrainError(str(exc)) from None
        except BaseException:
            self.close()
            raise

    def _setup(self, cfg: ExperimentConfig, resume: bool, latest: str) -> None:
        tr = cfg.train
        space = self.rollout.space
        obs_dim = int(np.prod(self.rollout.obs.shape[1:]))
        # Robot envs may expose their action table and observation names; they go into meta.
        spec = self.rollout.spec
        self.action_spec = action_spec_from_space(space, spec.action_table)
        action_dim = int(space.n) if self.rollout.discrete else int(space.shape[0])
        kwargs: Dict[str, Any] = {}
        load_guidance(cfg, obs_dim, space, kwargs)
        self.obs_rms = RunningMeanStd(obs_dim, cfg.algorithm.obs_clip)
        with torch.random.fork_rng():
            torch.manual_seed(tr.seed)
            self.learner = Learner(obs_dim, action_dim, self.rollout.discrete, cfg.algorithm,
                                   cfg.guidance, self.obs_rms, seed=tr.seed,
                                   action_bounds=None if self.rollout.discrete else (
                                       np.asarray(space.low), np.asarray(space.high)),
                                   **kwargs)
        self.algorithm = ALGORITHMS[cfg.algorithm.name]
        self.generator = torch.Generator().manual_seed(tr.seed)
        self.meta = make_meta(cfg.env.id, obs_dim, self.action_spec, cfg.algorithm.hidden,
                              cfg.algorithm.activation, task=cfg.env.task,
                              obs_names=spec.observation_names, task_frame=spec.task_frame,
                              eval_env_id=cfg.env.eval_id or cfg.env.id,
                              algorithm=cfg.algorithm.name, experiment=cfg.name)
        self.iteration = 0
        self.env_steps = 0
        self.best_eval = -math.inf
        self.wall_offset = 0.0
        self.last_eval: Dict[str, float] = {}
        #: Iterations recorded in checkpoints/latest.pt (None before the first one).
        self.checkpoint_iteration: Optional[int] = None
        self._t_start: Optional[float] = None
        #: An iteration whose update is done and whose evaluation is in flight.
        self._ahead: Optional[_Pending] = None
        self._running: Optional[int] = None
        self.run_dir.write_config(cfg)
        if resume:
            self._resume(latest)
        else:
            self._write_header()
            self.algorithm.setup(self.learner)  # e.g. the behavior-cloning warm start
            if self.learner.normalizer_updates:
                # Observation statistics from one batch of pi_0 before the first update. Its
                # steps train nothing and are not in env_steps (the budgets stay those of
                # normalize_obs: false); they are logged.
                batch, _, _ = self.rollout.collect(self.learner.policy, self.obs_rms,
                                                   self.steps_per_env, self.generator)
                self.learner.warm_up_normalizer(batch.raw_obs)
                LOG.info('observation statistics warmed up on %d steps of pi_0', batch.size)
        self.writer = self.run_dir.tensorboard_writer(tr.tensorboard)

    # ------------------------------------------------------------------------ persistence
    def _write_header(self) -> None:
        self.run_dir.write_header()

    def _append_metrics(self, row: Dict[str, Any]) -> None:
        self.run_dir.append_metrics(row)

    def _state(self, copy: bool) -> '_State':
        """Return what a checkpoint records: the live objects, or (``copy``) copies of them."""
        if not copy:
            return _State(self.learner.policy, self.obs_rms, self.learner.state_dict(),
                          self.generator.get_state())
        return _State(deepcopy(self.learner.policy), deepcopy(self.obs_rms),
                      deepcopy(self.learner.state_dict()), self.generator.get_state())

    def _trainer_state(self, state: '_State') -> Dict[str, Any]:
        return {'iteration': self.iteration, 'env_steps': self.env_steps,
                'best_eval': self.best_eval,
                'wall_time': self._wall() if state.wall is None else state.wall,
                'generator': state.generator, 'learner': state.learner,
                'config': to_dict(self.cfg)}

    def _resume(self, latest: str) -> None:
        obj = load_checkpoint(latest, expect_obs_dim=self.meta['observation']['dim'],
                              expect_action=self.action_spec)
        if 'trainer' not in obj:
            raise TrainError(f'{latest}: has no trainer state to resume from')
        state = obj['trainer']
        self.learner.policy.load_state_dict(obj['policy'])
        self.obs_rms.load_state_dict(obj['obs_rms'])
        self.learner.load_state_dict(state['learner'])
        self.generator.set_state(state['generator'])
        self.iteration = int(state['iteration'])
        self.env_steps = int(state['env_steps'])
        self.best_eval = float(state['best_eval'])
        self.wall_offset = float(state['wall_time'])
        self.checkpoint_iteration = self.iteration
        if self._t_start is not None:  # restored mid-run: the clock goes on from the checkpoint
            self._t_start = time.perf_counter()
        self.rollout.reseed(self.cfg.train.seed + ITERATION_SEED_STRIDE * self.iteration)
        self.run_dir.truncate_metrics(self.iteration)
        LOG.info('resumed %s at iteration %d', self.run_dir, self.iteration)

    def _wall(self) -> float:
        if self._t_start is None:
            return self.wall_offset
        return self.wall_offset + time.perf_counter() - self._t_start

    # ------------------------------------------------------------------------ public API
    @property
    def finished(self) -> bool:
        """True once ``train.iterations`` iterations are done."""
        return self.iteration >= self.cfg.train.iterations

    @property
    def interrupted_iteration(self) -> Optional[int]:
        """The iteration an exception cut short (its partial state is live), else None.

        Until :meth:`restore` brings back checkpoints/latest.pt, :meth:`iterate` and saving
        ``latest`` refuse: the policy may hold an update whose metrics row was never written.
        """
        return self._running

    def start(self) -> None:
        """Start the wall clock of this session (idempotent; :meth:`iterate` calls it)."""
        if self._t_start is None:
            self._t_start = time.perf_counter()

    def save_checkpoint(self, name: str = 'latest', with_state: Optional[bool] = None,
                        **extra_meta: Any) -> str:
        """Write ``checkpoints/<name>.pt`` atomically and return its path.

        ``with_state`` (default: ``name == 'latest'``) adds the trainer state a resume needs;
        ``extra_meta`` goes into the checkpoint's meta (e.g. ``eval_return``). An iteration
        whose evaluation is still in flight is completed first (its row is written).
        """
        if with_state is None:
            with_state = name == 'latest'
        if with_state and self._running is not None:
            raise TrainError(f'{self.run_dir}: iteration {self._running} was interrupted; '
                             'restore() the last checkpoint before saving the state')
        self.settle()
        return self._write_checkpoint(name, self._state(copy=False), with_state, extra_meta)

    def _write_checkpoint(self, name: str, state: '_State', with_state: bool,
                          extra_meta: Dict[str, Any]) -> str:
        path = os.path.join(self.ckpt_dir, f'{name}.pt')
        meta = dict(self.meta, iteration=self.iteration, env_steps=self.env_steps,
                    **extra_meta)
        save_checkpoint(path, state.policy, state.obs_rms, meta,
                        self._trainer_state(state) if with_state else None)
        if name == 'latest' and with_state:
            self.checkpoint_iteration = self.iteration
        return path

    def save_if_unsaved(self, **extra_meta: Any) -> Optional[str]:
        """Save ``latest`` if iterations finished since the last one (a stop between them).

        Returns its path, or None when there was nothing new or the running iteration was
        interrupted (checkpoints/latest.pt stays the last complete state).
        """
        if self._running is not None:
            return None
        self.settle()
        if self.checkpoint_iteration == self.iteration:
            return None
        meta = {'eval_return': self.last_eval.get('eval_return', math.nan)}
        meta.update(extra_meta)
        return self.save_checkpoint('latest', **meta)

    def settle(self) -> Optional[Dict[str, Any]]:
        """Complete the iteration whose evaluation is in flight, if any; return its row.

        With ``train.eval_worker`` :meth:`iterate` leaves the next iteration's update done
        and its evaluation running; this waits for it and writes its row and checkpoints.
        """
        pending, self._ahead = self._ahead, None
        if pending is None:
            return None
        return self._guarded(lambda: self._commit(pending))

    def restore(self) -> None:
        """Go back to checkpoints/latest.pt: policy, normaliser, learner, RNG and counters.

        Metrics rows after it are dropped, an evaluation in flight is dropped, and every env
        is reset (fresh episodes). Raises whatever an env's reset raises (e.g. a robot that
        is still gone); call it again.
        """
        latest = os.path.join(self.ckpt_dir, 'latest.pt')
        if not os.path.isfile(latest):
            raise TrainError(f'{self.run_dir}: no checkpoints/latest.pt to restore')
        self._ahead = None
        if self.evaluator is not None:
            self._guarded(self.evaluator.discard)
        self._resume(latest)
        self._running = None

    def run(self, should_stop: Optional[Callable[[], bool]] = None,
            on_iteration: Optional[Callable[[Dict[str, Any]], None]] = None
            ) -> Dict[str, float]:
        """Iterate until ``train.iterations`` are done, or ``should_stop()`` says so.

        ``should_stop`` is asked before each iteration (a running one always completes, and
        so does one whose evaluation is in flight); on a stop, iterations done since the
        last checkpoint are saved to latest.pt (:meth:`save_if_unsaved`, meta ``stopped:
        True``). ``on_iteration(row)`` sees each metrics row after its checkpoints are
        written. Can be called again after a stop or after :meth:`restore`. Returns the
        last evaluation.
        """
        tr = self.cfg.train
        self.start()
        bar = None
        if tr.progress:
            bar = tqdm(initial=self.iteration, total=tr.iterations, desc=self.cfg.name,
                       unit='it', dynamic_ncols=True)
        last_plot = 0.0

        def done(row: Dict[str, Any]) -> None:
            if bar is not None:
                bar.update(1)
                bar.set_postfix(train=f"{row['train_return']:.1f}",
                                eval=f"{row['eval_return']:.1f}",
                                delta_k=f"{row['delta_k']:.3g}")
            if on_iteration is not None:
                on_iteration(row)

        try:
            while not self.finished:
                if should_stop is not None and should_stop():
                    row = self.settle()
                    if row is not None:
                        done(row)
                    self.save_if_unsaved(stopped=True)
                    if tr.plot:
                        self.plot()
                    break
                done(self.iterate())
                due = (tr.plot_interval is not None
                       and time.perf_counter() - last_plot > tr.plot_interval)
                if tr.plot and (due or self.finished):
                    self.plot()
                    last_plot = time.perf_counter()
        finally:
            if bar is not None:
                bar.close()
            if self.writer is not None:
                self.writer.flush()
        return self.last_eval

    def iterate(self) -> Dict[str, Any]:
        """Run iteration ``self.iteration`` and return its metrics row (written to metrics.csv).

        Collects a batch, updates (Algorithm 1), evaluates every ``eval_every`` iterations and
        writes best/latest/snapshot checkpoints when due. With ``train.eval_worker`` the
        evaluation runs in the worker process while the next iteration collects and updates
        (that iteration's row comes from the next call, or from :meth:`settle`); the rows,
        checkpoints and evaluation numbers are those of evaluating in between. An exception
        (e.g. a lost robot) leaves :attr:`interrupted_iteration` set until :meth:`restore`;
        an iteration whose update was complete is written first.
        """
        if self._running is not None:
            raise TrainError(f'{self.run_dir}: iteration {self._running} was interrupted; '
                             'restore() the last checkpoint first')
        if self.finished:
            raise TrainError(f'{self.run_dir}: all {self.cfg.train.iterations} iterations '
                             'are done')
        self.start()
        return self._guarded(self._iterate)

    def _guarded(self, fn: Callable[[], Any]) -> Any:
        """Call ``fn``; a dead worker becomes a one-line TrainError."""
        try:
            return fn()
        except EnvWorkerError as exc:
            raise TrainError(str(exc)) from None

    def _iterate(self) -> Dict[str, Any]:
        k = self.iteration
        pending, self._ahead = self._ahead, None
        if pending is None:
            pending = self._advance(k, self.env_steps)
        ahead = None
        if pending.job is not None and k + 1 < self.cfg.train.iterations:
            # Iteration k + 1 collects and updates while the worker evaluates iteration k's
            # policy (a copy taken when it was submitted).
            try:
                ahead = self._advance(k + 1, pending.env_steps)
            except BaseException:
                try:  # iteration k is complete: keep it
                    self._commit(pending)
                finally:
                    self._running = self.iteration
                raise
        row = self._commit(pending)
        self._ahead = ahead
        return row

    def _advance(self, k: int, env_steps: int) -> '_Pending':
        """Collect and update iteration ``k``; evaluate it (serially) or submit it."""
        self._running = k
        tr = self.cfg.train
        t0 = time.perf_counter()
        policy = self.learner.policy
        rollout_time = 0.0
        collects = 0
        extras: List[Dict[str, float]] = []

        def collect() -> Collected:
            # Every batch starts fresh episodes (as the authors' sampler does): an episode's
            # return then belongs to the one policy that collected all of it, which is what
            # the delta_k test compares, and a resumed run re-seeds exactly as it would have.
            nonlocal rollout_time, collects
            t = time.perf_counter()
            self.rollout.reseed(tr.seed + ITERATION_SEED_STRIDE * k
                                + COLLECTION_SEED_STRIDE * collects)
            collects += 1
            batch, finished, extra = self.rollout.collect(policy, self.obs_rms,
                                                          self.steps_per_env, self.generator)
            if tr.finish_episodes and collects == 1:  # pi_k's batch: its returns count
                tail, steps = self.rollout.finish_episodes(
                    policy, self.obs_rms, self.generator, FINISH_LIMIT * self.steps_per_env)
                finished = finished + tail
                extra = dict(extra, finish_steps=steps)
            extras.append(extra)
            rollout_time += time.perf_counter() - t
            return Collected(batch, finished)

        result = self.algorithm.iteration(self.learner, collect)  # Algorithm 1 (or a baseline)
        env_steps += sum(b.size for b in result.batches)
        stats = dict(result.stats, update_time=time.perf_counter() - t0 - rollout_time)
        row = {'iteration': k, 'env_steps': env_steps, 'train_return': result.train_return,
               'delta_k': result.delta_k, 'train_episodes': result.train_episodes,
               'rollout_time': rollout_time, **extras[0], **stats}  # extras of pi_k's batch
        pending = _Pending(k, row, env_steps)
        if (k + 1) % tr.eval_every == 0 or k + 1 == tr.iterations:
            seed = tr.seed + EVAL_SEED_OFFSET
            if self.evaluator is not None:
                pending.job = self.evaluator.submit(policy, self.obs_rms, tr.eval_episodes,
                                                    seed)
                pending.state = self._state(copy=True)
                pending.wall = self._wall()
            else:
                t1 = time.perf_counter()
                pending.summary = summarize(evaluate(policy, self.eval_env, tr.eval_episodes,
                                                     seed, self.obs_rms), 'eval_')
                pending.eval_time = time.perf_counter() - t1
        self._running = None
        return pending

    def _commit(self, p: '_Pending') -> Dict[str, Any]:
        """Write iteration ``p.k``: its evaluation, best, its row, then latest and snapshots."""
        tr = self.cfg.train
        k, row = p.k, p.row
        self._running = k
        if p.job is not None:
            t1 = time.perf_counter()
            rows, p.eval_time = self.evaluator.result(p.job)
            LOG.debug('iteration %d: waited %.2f s for its evaluation', k,
                      time.perf_counter() - t1)
            p.summary = summarize(rows, 'eval_')
        state = p.state if p.state is not None else self._state(copy=False)
        self.iteration = k + 1
        self.env_steps = p.env_steps
        if p.summary is not None:
            self.last_eval = p.summary
            row.update(self.last_eval)
            row['eval_time'] = p.eval_time
            if self.last_eval['eval_return'] > self.best_eval:
                self.best_eval = self.last_eval['eval_return']
                self._write_checkpoint('best', state, False, {'eval_return': self.best_eval})
        else:
            row['eval_return'] = math.nan
        row['wall_time'] = p.wall if p.wall is not None else self._wall()
        state = state._replace(wall=row['wall_time'])
        # The row goes to metrics.csv before latest.pt records the iteration as done: a kill
        # between the two leaves a row that resuming drops and redoes, never a missing row.
        self._append_metrics(row)
        self._running = None
        meta = {'eval_return': row['eval_return']}
        if (k + 1) % tr.checkpoint_every == 0 or k + 1 == tr.iterations:
            self._write_checkpoint('latest', state, True, meta)
        if tr.snapshot_every and (k + 1) % tr.snapshot_every == 0:
            self._write_checkpoint(f'iter_{k + 1:04d}', state, False, meta)
        if self.writer is not None:
            for key, value in row.items():
                if key != 'iteration' and isinstance(value, (int, float)) \
                        and math.isfinite(value):
                    group = 'charts' if 'return' in key or key == 'delta_k' else 'losses'
                    self.writer.add_scalar(f'{group}/{key}', value, self.env_steps)
        LOG.debug('iteration %d: %s', k, row)
        return row

    def plot(self) -> None:
        """Write learning_curve.png (eval and train return vs env steps) atomically."""
        self.run_dir.plot(self.cfg.name)

    def close(self) -> None:
        """Close the envs and the workers (an iteration still in flight is dropped)."""
        if getattr(self, '_ahead', None) is not None:
            LOG.info('iteration %d: closed before its evaluation came back; dropped',
                     self._ahead.k)
            self._ahead = None
        try:
            if self.evaluator is not None:
                self.evaluator.close()
            if self.eval_env is not None:
                self.eval_env.close()
        finally:
            self.rollout.close()
            if self.writer is not None:
                self.writer.close()


def train(cfg: ExperimentConfig, run_dir: str, resume: bool = False) -> Dict[str, float]:
    trainer = Trainer(cfg, run_dir, resume)
    try:
        return trainer.run()
    finally:
        trainer.close()
