"""Ray as the engine for many runs: an executor of 1-CPU tasks, and hyperparameter sweeps.

An optional extra (requirements-extras.txt), never needed on the robot: only ``logo pipeline
--executor ray``, ``benchmarks/figure1.py run --executor ray`` and ``logo sweep`` import this
module.

:class:`RayExecutor` has the part of ``concurrent.futures.Executor`` the pipeline's job
queue uses (``submit`` returning a ``concurrent.futures.Future``, ``shutdown``, ``with``):
each job is one Ray task of ``num_cpus=1``, run by any node of the cluster. A training job
resumes from its run directory (``checkpoints/latest.pt``), so a task Ray retries after a
lost node continues the run; the run directories must then be on a path every node sees
(``--storage``). Without ``--address`` a local cluster is started on this machine with
every port on 127.0.0.1 (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``: Ray's single-machine
mode) and usage statistics off; ``--address HOST:PORT`` (or ``auto``) joins a running
cluster (``ray start --head`` on one machine, ``ray start --address HOST:PORT`` on the
others).

``logo sweep``: :func:`sweep` runs a Ray Tune search over config keys (``--space``), one
trial per sampled config, each a ``Trainer`` run in its own run directory that reports every
metrics row through the trainer's per-iteration hook (``on_iteration``); the searcher is
Optuna's TPE (``--search optuna``) or a grid / random variant generator (``--search grid``).
A sweep whose driver stopped is resumed with ``--resume`` (Tune restores the experiment
from ``STORAGE/NAME``; an unfinished trial continues its run directory).
"""
import concurrent.futures
import json
import logging
import math
import os
from typing import Any, Callable, Dict, List, Optional, Sequence

from logo_agent.core.config import ConfigError, load_config
from logo_agent.training.trainer import Trainer
import optuna
import ray
from ray import tune
from ray.tune.search.optuna import OptunaSearch

LOG = logging.getLogger(__name__)


class RayEngineError(RuntimeError):
    """Ray cannot run the jobs (one-line message)."""


def init_ray(address: Optional[str] = None, num_cpus: Optional[int] = None) -> bool:
    """Connect to ``address``, or start a local cluster; return whether this call started it.

    An already initialised Ray (a test's ``ray.init``) is used as it is.
    """
    if ray.is_initialized():
        return False
    os.environ.setdefault('RAY_USAGE_STATS_ENABLED', '0')
    kwargs: Dict[str, Any] = {'include_dashboard': False, 'configure_logging': False,
                              'log_to_driver': False}
    try:
        if address:
            ray.init(address=address, **kwargs)
        else:
            # A cluster of this machine alone: every port on loopback.
            os.environ.setdefault('RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER', '0')
            ray.init(num_cpus=num_cpus, **kwargs)
    except (ConnectionError, RuntimeError, ValueError) as err:
        where = f'the cluster at {address}' if address else 'a local Ray cluster'
        raise RayEngineError(f'cannot start or reach {where}: '
                             f'{" ".join(str(err).split())[:200]}') from None
    return True


def cluster_cpus() -> int:
    """Return the CPUs of the connected cluster (at least 1)."""
    return max(1, int(ray.cluster_resources().get('CPU', 1)))


class RayExecutor:
    """Jobs as Ray tasks of 1 CPU, behind the executor interface (see the module docstring)."""

    def __init__(self, address: Optional[str] = None, num_cpus: Optional[int] = None,
                 max_retries: int = 2) -> None:
        self._started = init_ray(address, num_cpus)
        self.max_retries = max_retries
        self._remote: Dict[Callable, Any] = {}
        self._refs: List[Any] = []

    def submit(self, fn: Callable, *args: Any) -> concurrent.futures.Future:
        """Run ``fn(*args)`` as a Ray task of 1 CPU; return its future."""
        remote = self._remote.get(fn)
        if remote is None:
            remote = self._remote[fn] = ray.remote(num_cpus=1,
                                                   max_retries=self.max_retries)(fn)
        ref = remote.remote(*args)
        self._refs.append(ref)
        return ref.future()

    def shutdown(self, wait: bool = True, cancel_futures: bool = False) -> None:
        """Cancel the tasks still running when ``cancel_futures``; stop a cluster we started."""
        if cancel_futures:
            for ref in self._refs:
                try:
                    ray.cancel(ref, force=True)
                except Exception:  # noqa: BLE001 - a finished task cannot be cancelled
                    pass
        self._refs.clear()
        if self._started:
            ray.shutdown()
            self._started = False

    def __enter__(self) -> 'RayExecutor':
        return self

    def __exit__(self, kind, value, traceback) -> None:
        self.shutdown(cancel_futures=kind is not None)


# ---------------------------------------------------------------------------- sweeps

#: ``--space`` kinds: KEY=KIND:ARGS.
SPACE_KINDS = ('uniform', 'loguniform', 'randint', 'choice', 'grid')


def _value(text: str) -> Any:
    try:
        return json.loads(text)
    except ValueError:
        return text


def parse_space(items: Sequence[str]) -> Dict[str, Any]:
    """Return the Tune search space of ``--space KEY=KIND:ARGS`` items.

    ``uniform:LOW:HIGH``, ``loguniform:LOW:HIGH``, ``randint:LOW:HIGH`` (HIGH excluded),
    ``choice:A,B,...`` (sampled), ``grid:A,B,...`` (every value; with ``--search grid``).
    """
    space: Dict[str, Any] = {}
    for item in items:
        key, sep, spec = item.partition('=')
        kind, _, args = spec.partition(':')
        if not sep or not key or kind not in SPACE_KINDS or not args:
            raise ConfigError(f'--space {item!r}: expected KEY=KIND:ARGS with KIND one of '
                              f'{", ".join(SPACE_KINDS)} (e.g. guidance.delta_0='
                              'loguniform:0.001:0.1)')
        try:
            if kind in ('choice', 'grid'):
                values = [_value(v) for v in args.split(',')]
                space[key] = tune.choice(values) if kind == 'choice' else tune.grid_search(values)
            else:
                low, high = (float(v) for v in args.split(':'))
                space[key] = {'uniform': tune.uniform, 'loguniform': tune.loguniform,
                              'randint': lambda a, b: tune.randint(int(a), int(b))}[kind](
                                  low, high)
        except ValueError as err:
            raise ConfigError(f'--space {item!r}: {err}') from None
    if not space:
        raise ConfigError('--space: give at least one KEY=KIND:ARGS')
    return space


def _overrides(params: Dict[str, Any]) -> List[str]:
    return [f'{key}={json.dumps(value)}' for key, value in sorted(params.items())]


def run_trial(params: Dict[str, Any], config_path: str, base_overrides: Sequence[str],
              runs_dir: str) -> None:
    """One Tune trial: train ``config_path`` with ``params`` over it, reporting each row."""
    trial = tune.get_context().get_trial_id()
    run_dir = os.path.join(runs_dir, trial)
    cfg = load_config(config_path, list(base_overrides) + _overrides(params))
    resume = os.path.isfile(os.path.join(run_dir, 'checkpoints', 'latest.pt'))
    trainer = Trainer(cfg, run_dir, resume=resume)

    def report(row: Dict[str, Any]) -> None:
        metrics = {k: float(v) for k, v in row.items()
                   if isinstance(v, (int, float)) and math.isfinite(float(v))}
        tune.report(dict(metrics, run_dir=run_dir))

    try:
        trainer.run(on_iteration=report)
    finally:
        trainer.close()


def sweep(config_path: str, space_items: Sequence[str], samples: int, storage: str,
          name: str, search: str = 'optuna', metric: str = 'eval_return', mode: str = 'max',
          overrides: Sequence[str] = (), resume: bool = False, address: Optional[str] = None,
          seed: int = 0, max_concurrent: Optional[int] = None) -> Dict[str, Any]:
    """Run (or resume) a Ray Tune search; return the best trial's config and metric."""
    if search not in ('optuna', 'grid'):
        raise ConfigError(f"--search must be 'optuna' or 'grid', got {search!r}")
    if mode not in ('max', 'min'):
        raise ConfigError(f"--mode must be 'max' or 'min', got {mode!r}")
    space = parse_space(space_items)
    load_config(config_path, list(overrides))  # a bad config is a one-line error, here
    config_path = os.path.abspath(config_path)
    storage = os.path.abspath(storage)
    runs_dir = os.path.join(storage, name, 'runs')
    os.makedirs(runs_dir, exist_ok=True)
    started = init_ray(address)
    try:
        trainable = tune.with_resources(
            tune.with_parameters(run_trial, config_path=config_path,
                                 base_overrides=list(overrides), runs_dir=runs_dir),
            {'cpu': 1})
        path = os.path.join(storage, name)
        if resume:
            if not tune.Tuner.can_restore(path):
                raise ConfigError(f'--resume: {path} holds no sweep to resume')
            tuner = tune.Tuner.restore(path, trainable, resume_errored=True)
        else:
            if tune.Tuner.can_restore(path):
                raise ConfigError(f'{path} already holds a sweep: pass --resume to continue '
                                  'it or choose another --name')
            tuner = tune.Tuner(
                trainable, param_space=space,
                tune_config=tune.TuneConfig(
                    metric=metric, mode=mode, num_samples=samples,
                    search_alg=_searcher(search, space, metric, mode, seed, max_concurrent),
                    max_concurrent_trials=max_concurrent),
                run_config=tune.RunConfig(name=name, storage_path=storage, verbose=0))
        results = tuner.fit()
        errors = [r for r in results if r.error is not None]
        if errors:
            first = ' '.join(str(errors[0].error).split())[:200]
            raise RayEngineError(f'{len(errors)} of {len(results)} trials failed: {first}')
        best = results.get_best_result(metric=metric, mode=mode, scope='last')
    finally:
        if started:
            ray.shutdown()
    return {'name': name, 'storage': path, 'trials': len(results), 'metric': metric,
            'mode': mode, 'best_config': best.config,
            'best_value': best.metrics.get(metric),
            'best_run_dir': best.metrics.get('run_dir')}


def _searcher(search: str, space: Dict[str, Any], metric: str, mode: str, seed: int,
              max_concurrent: Optional[int]) -> Any:
    if search == 'grid':
        return None  # Tune's variant generator: every grid value, the others sampled
    grid = [key for key, value in space.items() if isinstance(value, dict)]
    if grid:
        raise ConfigError(f'--space {", ".join(grid)}: grid values need --search grid '
                          '(Optuna samples; use choice:)')
    return OptunaSearch(sampler=optuna.samplers.TPESampler(seed=seed))
