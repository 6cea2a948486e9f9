"""Training loop: the LOGO/baseline update per iteration, evaluation, checkpoints.

The rollouts are :class:`~logo_agent.training.rollout.VectorRollout`; the files a run leaves
(config.yaml, metrics.csv, the learning curve, TensorBoard events) are
:class:`~logo_agent.training.rundir.RunDir`'s. Checkpoints go to ``<run_dir>/checkpoints/``.
``Trainer(cfg, run_dir, resume=True)`` continues a run from ``checkpoints/latest.pt`` (the
metrics rows after that checkpoint are dropped; the envs are re-seeded from the seed and the
iteration, so a resumed run is not bit-identical).

Driving a trainer (what ``logo train`` and the learner node do)::

    trainer = Trainer(cfg, run_dir)
    trainer.run(should_stop=stop_event.is_set, on_iteration=publish)  # or, by hand:
    while not trainer.finished:
        row = trainer.iterate()          # one iteration; its metrics.csv row
    trainer.save_checkpoint('latest')    # checkpoints/latest.pt, with the state to resume
    trainer.restore()                    # back to checkpoints/latest.pt (e.g. a robot was lost)
"""
import logging
import math
import os
import time
from typing import Any, Callable, Dict, List, Optional

from logo_agent.algo.guidance import BehaviorPolicyCost, Projection
from logo_agent.algo.logo import ALGORITHMS, Collected, Learner
from logo_agent.core.checkpoint import (
    action_spec_from_space, CheckpointError, load_checkpoint, make_meta,
    policy_from_checkpoint, save_checkpoint,
)
from logo_agent.core.config import ConfigError, ExperimentConfig, to_dict
from logo_agent.core.demos import load_demonstration_set
from logo_agent.core.policies import RunningMeanStd
from logo_agent.training.evaluation import evaluate, summarize
from logo_agent.training.rollout import make_env, VectorRollout
from logo_agent.training.rundir import RunDir, TrainError
import numpy as np
import torch
from tqdm import tqdm


LOG = logging.getLogger(__name__)

#: The algorithms whose guidance or reward comes from the discriminator B.
DISCRIMINATOR_ALGORITHMS = ('logo', 'gail', 'pofd')


def load_guidance(cfg: ExperimentConfig, obs_dim: int, action_space, learner_kwargs: dict
                  ) -> None:
    """Fill ``behavior`` or ``demonstrations`` of ``learner_kwargs`` from ``cfg.guidance``."""
    g = cfg.guidance
    proj = Projection(g.projection, obs_dim)
    if g.type == 'policy':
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
                task=cfg.env.task)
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
        self.run_dir = os.path.abspath(run_dir)
        self.ckpt_dir = os.path.join(self.run_dir, 'checkpoints')
        self.rundir = RunDir(self.run_dir)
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
        self.rollout = VectorRollout(cfg.env.id, cfg.env.kwargs, cfg.env.num_envs, tr.seed)
        try:
            self.eval_env = make_env(cfg.env.eval_id or cfg.env.id,
                                     cfg.env.eval_kwargs if cfg.env.eval_id else cfg.env.kwargs)
        except BaseException:
            self.rollout.close()
            raise
        space = self.rollout.space
        obs_dim = int(np.prod(self.rollout.obs.shape[1:]))
        # Robot envs may expose their action table and observation names; they go into meta.
        unwrapped = self.rollout.envs[0].unwrapped
        self.action_spec = action_spec_from_space(space, getattr(unwrapped, 'action_table',
                                                                 None))
        action_dim = int(space.n) if self.rollout.discrete else int(space.shape[0])
        kwargs: Dict[str, Any] = {}
        load_guidance(cfg, obs_dim, space, kwargs)
        self.obs_rms = RunningMeanStd(obs_dim)
        with torch.random.fork_rng():
            torch.manual_seed(tr.seed)
            self.learner = Learner(obs_dim, action_dim, self.rollout.discrete, cfg.algorithm,
                                   cfg.guidance, self.obs_rms, seed=tr.seed,
                                   action_bounds=None if self.rollout.discrete else (
                                       np.asarray(space.low), np.asarray(space.high)),
                                   **kwargs)
        self.algorithm = ALGORITHMS[cfg.algorithm.name]
        self.generator = torch.Generator().manual_seed(tr.seed)
        names = getattr(unwrapped, 'observation_names', None)
        self.meta = make_meta(cfg.env.id, obs_dim, self.action_spec, cfg.algorithm.hidden,
                              cfg.algorithm.activation, task=cfg.env.task,
                              obs_names=None if names is None else [str(n) for n in names],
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
        self._running: Optional[int] = None
        self.rundir.write_config(cfg)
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
        self.writer = self.rundir.tensorboard_writer(tr.tensorboard)

    # ------------------------------------------------------------------------ persistence
    def _write_header(self) -> None:
        self.rundir.write_header()

    def _append_metrics(self, row: Dict[str, Any]) -> None:
        self.rundir.append_metrics(row)

    def _trainer_state(self) -> Dict[str, Any]:
        return {'iteration': self.iteration, 'env_steps': self.env_steps,
                'best_eval': self.best_eval, 'wall_time': self._wall(),
                'generator': self.generator.get_state(), 'learner': self.learner.state_dict(),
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
        self.rollout.reseed(self.cfg.train.seed + 7919 * self.iteration)
        self.rundir.truncate_metrics(self.iteration)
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
        ``extra_meta`` goes into the checkpoint's meta (e.g. ``eval_return``).
        """
        if with_state is None:
            with_state = name == 'latest'
        if with_state and self._running is not None:
            raise TrainError(f'{self.run_dir}: iteration {self._running} was interrupted; '
                             'restore() the last checkpoint before saving the state')
        path = os.path.join(self.ckpt_dir, f'{name}.pt')
        meta = dict(self.meta, iteration=self.iteration, env_steps=self.env_steps,
                    **extra_meta)
        save_checkpoint(path, self.learner.policy, self.obs_rms, meta,
                        self._trainer_state() if with_state else None)
        if name == 'latest' and with_state:
            self.checkpoint_iteration = self.iteration
        return path

    def save_if_unsaved(self, **extra_meta: Any) -> Optional[str]:
        """Save ``latest`` if iterations finished since the last one (a stop between them).

        Returns its path, or None when there was nothing new or the running iteration was
        interrupted (checkpoints/latest.pt stays the last complete state).
        """
        if self._running is not None or self.checkpoint_iteration == self.iteration:
            return None
        meta = {'eval_return': self.last_eval.get('eval_return', math.nan)}
        meta.update(extra_meta)
        return self.save_checkpoint('latest', **meta)

    def restore(self) -> None:
        """Go back to checkpoints/latest.pt: policy, normaliser, learner, RNG and counters.

        Metrics rows after it are dropped and every env is reset (fresh episodes). Raises
        whatever an env's reset raises (e.g. a robot that is still gone); call it again.
        """
        latest = os.path.join(self.ckpt_dir, 'latest.pt')
        if not os.path.isfile(latest):
            raise TrainError(f'{self.run_dir}: no checkpoints/latest.pt to restore')
        self._resume(latest)
        self._running = None

    def run(self, should_stop: Optional[Callable[[], bool]] = None,
            on_iteration: Optional[Callable[[Dict[str, Any]], None]] = None
            ) -> Dict[str, float]:
        """Iterate until ``train.iterations`` are done, or ``should_stop()`` says so.

        ``should_stop`` is asked before each iteration (a running one always completes); on a
        stop, iterations done since the last checkpoint are saved to latest.pt
        (:meth:`save_if_unsaved`, meta ``stopped: True``). ``on_iteration(row)`` sees each
        metrics row after its checkpoints are written. Can be called again after a stop or
        after :meth:`restore`. Returns the last evaluation.
        """
        tr = self.cfg.train
        self.start()
        bar = None
        if tr.progress:
            bar = tqdm(initial=self.iteration, total=tr.iterations, desc=self.cfg.name,
                       unit='it', dynamic_ncols=True)
        last_plot = 0.0
        try:
            while not self.finished:
                if should_stop is not None and should_stop():
                    self.save_if_unsaved(stopped=True)
                    if tr.plot:
                        self.plot()
                    break
                row = self.iterate()
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(train=f"{row['train_return']:.1f}",
                                    eval=f"{row['eval_return']:.1f}",
                                    delta_k=f"{row['delta_k']:.3g}")
                if on_iteration is not None:
                    on_iteration(row)
                if tr.plot and (time.perf_counter() - last_plot > 20.0 or self.finished):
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
        writes best/latest/snapshot checkpoints when due. An exception (e.g. a lost robot)
        leaves :attr:`interrupted_iteration` set until :meth:`restore`.
        """
        if self._running is not None:
            raise TrainError(f'{self.run_dir}: iteration {self._running} was interrupted; '
                             'restore() the last checkpoint first')
        if self.finished:
            raise TrainError(f'{self.run_dir}: all {self.cfg.train.iterations} iterations '
                             'are done')
        self.start()
        k = self.iteration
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
            self.rollout.reseed(tr.seed + 7919 * k + 104729 * collects)
            collects += 1
            batch, finished, extra = self.rollout.collect(policy, self.obs_rms,
                                                          self.steps_per_env, self.generator)
            extras.append(extra)
            rollout_time += time.perf_counter() - t
            return Collected(batch, finished)

        result = self.algorithm.iteration(self.learner, collect)  # Algorithm 1 (or a baseline)
        self.env_steps += sum(b.size for b in result.batches)
        stats = dict(result.stats, update_time=time.perf_counter() - t0 - rollout_time)
        train_return, delta_k = result.train_return, result.delta_k
        self.iteration = k + 1
        row = {'iteration': k, 'env_steps': self.env_steps, 'train_return': train_return,
               'delta_k': delta_k, 'train_episodes': result.train_episodes,
               'rollout_time': rollout_time, **extras[0], **stats}  # extras of pi_k's batch
        last = k + 1 == tr.iterations
        if (k + 1) % tr.eval_every == 0 or last:
            t1 = time.perf_counter()
            self.last_eval = summarize(evaluate(policy, self.eval_env, tr.eval_episodes,
                                                tr.seed + 100000, self.obs_rms), 'eval_')
            row.update(self.last_eval)
            row['eval_time'] = time.perf_counter() - t1
            if self.last_eval['eval_return'] > self.best_eval:
                self.best_eval = self.last_eval['eval_return']
                self.save_checkpoint('best', eval_return=self.best_eval)
        else:
            row['eval_return'] = math.nan
        row['wall_time'] = self._wall()
        # The row goes to metrics.csv before latest.pt records the iteration as done: a kill
        # between the two leaves a row that resuming drops and redoes, never a missing row.
        self._append_metrics(row)
        self._running = None
        if (k + 1) % tr.checkpoint_every == 0 or last:
            self.save_checkpoint('latest', eval_return=row['eval_return'])
        if tr.snapshot_every and (k + 1) % tr.snapshot_every == 0:
            self.save_checkpoint(f'iter_{k + 1:04d}', eval_return=row['eval_return'])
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
        self.rundir.plot(self.cfg.name)

    def close(self) -> None:
        self.rollout.close()
        self.eval_env.close()
        if self.writer is not None:
            self.writer.close()


def train(cfg: ExperimentConfig, run_dir: str, resume: bool = False) -> Dict[str, float]:
    trainer = Trainer(cfg, run_dir, resume)
    try:
        return trainer.run()
    finally:
        trainer.close()
