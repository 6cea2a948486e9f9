"""Env and evaluation worker processes: they end on close, on errors, on Ctrl-C and on a kill.

The same batches as in-process envs are tested in test_rollout.py; here the processes' lives:
no worker outlives its trainer (closed, failed, interrupted with SIGINT to the process group
as a terminal's Ctrl-C does, or SIGKILLed), and a worker that dies is a one-line error
naming the env, never a hang.
"""
from multiprocessing import forkserver, resource_tracker
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from logo_agent.core.config import ConfigError, load_config
from logo_agent.core.policies import Policy, RunningMeanStd
from logo_agent.envs.vector import EnvWorkerError
from logo_agent.training.evaluation import EvaluationWorker
from logo_agent.training.rollout import VectorRollout
from logo_agent.training.rundir import read_metrics, TrainError
from logo_agent.training.trainer import Trainer
import numpy as np
import pytest
import torch
import yaml

KINEMATIC = 'logo_agent/KinematicWaypoint-v0'


def _gone(pid: int) -> bool:
    """Return whether ``pid`` stopped running (a zombie waiting for its reaper counts as gone)."""
    try:
        with open(f'/proc/{pid}/stat', encoding='utf-8') as f:
            return f.read().rsplit(')', 1)[1].split()[0] in ('Z', 'X')
    except (FileNotFoundError, ProcessLookupError):
        return True


def _wait_gone(pids, timeout: float = 15.0) -> list:
    """Wait until every pid is gone; return the ones still running after ``timeout``."""
    end = time.monotonic() + timeout
    left = list(pids)
    while left and time.monotonic() < end:
        left = [p for p in left if not _gone(p)]
        time.sleep(0.05)
    return left


def _descendants(pid: int) -> set:
    """Every process below ``pid`` (children, their children...), read from /proc."""
    parents = {}
    for name in os.listdir('/proc'):
        if name.isdigit():
            try:
                with open(f'/proc/{name}/stat', encoding='utf-8') as f:
                    parents[int(name)] = int(f.read().rsplit(')', 1)[1].split()[1])
            except (FileNotFoundError, ProcessLookupError, IndexError, ValueError):
                pass
    out, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, parent in parents.items() if parent in frontier} - out
        out |= frontier
    return out


def _policy(rollout):
    torch.manual_seed(0)
    return Policy(rollout.obs.shape[1], int(rollout.space.n), True, (16, 16))


@pytest.mark.parametrize('collect_in_workers', [False, True])
def test_workers_exit_on_close_and_the_rollout_cannot_be_used_after_a_worker_dies(
        collect_in_workers):
    rollout = VectorRollout(KINEMATIC, {}, 4, seed=0, workers=2,
                            collect_in_workers=collect_in_workers)
    pids = list(rollout.vec.pids)
    try:
        assert len(pids) == 2 and not any(_gone(p) for p in pids)
        os.kill(pids[1], signal.SIGKILL)
        start = time.monotonic()
        with pytest.raises(EnvWorkerError) as err:
            rollout.collect(_policy(rollout), RunningMeanStd(3), 50,
                            torch.Generator().manual_seed(0))
        assert time.monotonic() - start < 10.0  # noticed, not a hang
        message = str(err.value)
        assert '\n' not in message and KINEMATIC in message and 'env worker 1' in message
        assert 'died' in message and 'envs 2-3' in message
        with pytest.raises(EnvWorkerError, match='closed after an error'):
            rollout.reseed(1)
    finally:
        rollout.close()
    assert _wait_gone(pids) == []
    rollout.close()  # idempotent


def test_a_bad_env_in_a_worker_is_the_same_error_and_leaves_no_worker(tmp_path):
    before = _descendants(os.getpid())
    with pytest.raises(ConfigError, match=r"env.id: cannot make 'logo_agent/NoSuchEnv-v0'"):
        VectorRollout('logo_agent/NoSuchEnv-v0', {}, 2, seed=0, workers=2)
    # an env whose constructor raises in the worker: one line naming the env and the error
    with pytest.raises(EnvWorkerError, match=r'^logo_agent/KinematicWaypoint-v0: env worker '
                       r'\d \(env \d, pid \d+\): ValueError: reward: expected'):
        VectorRollout(KINEMATIC, {'reward': 'shaped'}, 2, seed=0, workers=2)
    assert _wait_gone(_descendants(os.getpid()) - before - _forkserver()) == []


def _forkserver() -> set:
    """Return the fork server (it lives as long as this process, by design) and its tracker."""
    pids = set()
    for obj in (forkserver._forkserver, resource_tracker._resource_tracker):
        pid = getattr(obj, '_forkserver_pid', None) or getattr(obj, '_pid', None)
        if pid:
            pids.add(pid)
    return pids


def test_an_exception_in_the_parent_then_close_leaves_no_worker():
    rollout = VectorRollout(KINEMATIC, {}, 2, seed=0, workers=2)
    pids = list(rollout.vec.pids)

    class Broken(Policy):
        def parameters(self, *args, **kwargs):  # what a rollout's sampler reads first
            raise RuntimeError('policy broke')

    try:
        with pytest.raises(RuntimeError, match='policy broke'):
            rollout.collect(Broken(3, 15, True, (8,)), RunningMeanStd(3), 10,
                            torch.Generator())
    finally:
        rollout.close()
    assert _wait_gone(pids) == []


def test_env_workers_must_fit_the_env_count(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('env: {num_envs: 2, workers: 3}\n')
    with pytest.raises(ConfigError, match=r'^env.workers: must be 0 .* or 1..env.num_envs '
                       r'\(2\) worker processes, got 3 \(in .*bad.yaml\)$'):
        load_config(str(path))
    path.write_text('env: {num_envs: 2, workers: -1}\n')
    with pytest.raises(ConfigError, match='env.workers'):
        load_config(str(path))


def test_collecting_in_workers_needs_env_workers(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('env: {num_envs: 2, collect_in_workers: true}\n')
    with pytest.raises(ConfigError, match=r'^env.collect_in_workers: needs env.workers >= 1'):
        load_config(str(path))
    path.write_text('env: {num_envs: 2, workers: 1, collect_in_workers: 1}\n')
    with pytest.raises(ConfigError, match='env.collect_in_workers: must be true or false'):
        load_config(str(path))


def test_a_run_whose_workers_collect_whole_shares_trains_and_resumes_alike(tmp_path):
    # Two runs of 3 iterations: straight through, and 2 then resumed for the third. The
    # workers' batches come from per-env streams seeded from the run's generator, which the
    # checkpoint carries: the resumed run's rows equal the straight one's.
    def run(name, iterations, resume=False):
        path = tmp_path / f'{name}.yaml'
        path.write_text(yaml.safe_dump({
            'name': name, 'env': {'id': KINEMATIC, 'num_envs': 3, 'workers': 2,
                                  'collect_in_workers': True,
                                  'kwargs': {'reward': 'dense',
                                             'task_overrides': {'episode_seconds': 2.0}}},
            'algorithm': {'name': 'trpo', 'hidden': [16, 16], 'value_iters': 3},
            'train': {'iterations': iterations, 'batch_size': 96, 'eval_every': 1000,
                      'eval_episodes': 1, 'eval_worker': False, 'tensorboard': False,
                      'plot': False, 'progress': False}}))
        trainer = Trainer(load_config(str(path)), str(tmp_path / name), resume=resume)
        try:
            trainer.run()
        finally:
            trainer.close()
        return read_metrics(str(tmp_path / name))

    straight = run('straight', 3)
    run('resumed', 2)
    (tmp_path / 'resumed.yaml').write_text(
        (tmp_path / 'resumed.yaml').read_text().replace('iterations: 2', 'iterations: 3'))
    resumed = run('resumed', 3, resume=True)
    keys = ('env_steps', 'train_return', 'improve_kl', 'value_loss')
    assert len(straight) == len(resumed) == 3
    np.testing.assert_array_equal([[float(r[k]) for k in keys] for r in resumed],
                                  [[float(r[k]) for k in keys] for r in straight])
    assert all(r['train_episodes'] > 0 for r in straight)


def _train_config(tmp_path: Path, **train) -> Path:
    path = tmp_path / 'workers.yaml'
    path.write_text(yaml.safe_dump({
        'name': 'workers',
        'env': {'id': KINEMATIC, 'num_envs': 2, 'workers': 2, 'kwargs': {'reward': 'dense'}},
        'algorithm': {'name': 'trpo', 'hidden': [16, 16], 'value_iters': 3},
        'train': {'iterations': 10000, 'batch_size': 128, 'eval_episodes': 1, 'eval_worker': True,
                  'tensorboard': False, 'plot': False, 'progress': False, **train},
    }))
    return path


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start_training(tmp_path: Path):
    cfg = _train_config(tmp_path)
    log = open(tmp_path / 'train.log', 'w', encoding='utf-8')
    env = dict(os.environ, OMP_NUM_THREADS='1')
    # A session of its own: SIGINT to its process group is what a terminal's Ctrl-C sends.
    # SIGINT as a terminal leaves it: a suite started as a background job of a script
    # inherits SIGINT ignored, and a trainer that inherits that rightly ignores Ctrl-C.
    proc = subprocess.Popen([sys.executable, '-X', 'faulthandler', '-m', 'logo_agent.cli',
                             'train', str(cfg),
                             '--run-dir', str(tmp_path / 'run')], stdout=log,
                            stderr=subprocess.STDOUT, env=env, start_new_session=True,
                            preexec_fn=_default_sigint)
    metrics = tmp_path / 'run' / 'metrics.csv'
    end = time.monotonic() + 120
    while time.monotonic() < end and proc.poll() is None:
        if metrics.is_file() and len(metrics.read_text().splitlines()) >= 3:
            break
        time.sleep(0.1)
    assert proc.poll() is None, (tmp_path / 'train.log').read_text()[-2000:]
    workers = _descendants(proc.pid)
    # the fork server, two env workers, the evaluation worker (and a resource tracker)
    assert len(workers) >= 4, workers
    return proc, workers


@pytest.mark.parametrize('how', ['ctrl_c', 'sigkill'])
def test_no_worker_outlives_an_interrupted_or_killed_trainer(tmp_path, how):
    proc, workers = _start_training(tmp_path)
    try:
        if how == 'ctrl_c':
            os.killpg(proc.pid, signal.SIGINT)
            try:
                code = proc.wait(120)  # a hang detector, generous for a loaded machine
            except subprocess.TimeoutExpired:
                os.kill(proc.pid, signal.SIGABRT)  # faulthandler: every thread's stack
                time.sleep(3)
                pytest.fail('no exit 120 s after Ctrl-C:\n'
                            + (tmp_path / 'train.log').read_text()[-6000:])
            assert code == 130, (tmp_path / 'train.log').read_text()[-2000:]
            assert 'logo: interrupted' in (tmp_path / 'train.log').read_text()
        else:
            proc.kill()
            proc.wait(30)
        assert _wait_gone(workers) == [], 'orphan worker processes'
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        for pid in workers:
            if not _gone(pid):
                os.kill(pid, signal.SIGKILL)


def test_an_evaluation_worker_that_dies_is_a_one_line_error(tmp_path):
    cfg = load_config(str(_train_config(tmp_path, iterations=4)))
    trainer = Trainer(cfg, str(tmp_path / 'run'))
    try:
        trainer.iterate()  # row 0; iteration 1 is updated and its evaluation in flight
        pid = trainer.evaluator.pid
        os.kill(pid, signal.SIGKILL)
        with pytest.raises(TrainError) as err:
            trainer.iterate()
        message = str(err.value)
        assert '\n' not in message and KINEMATIC in message
        assert f'evaluation worker (pid {pid}) died' in message
        # Iteration 1's evaluation may have come back before the kill: then it is written
        # and iteration 2, whose evaluation could not be sent, is the interrupted one.
        assert trainer.interrupted_iteration in (1, 2)
        assert trainer.iteration == trainer.interrupted_iteration
        rows = read_metrics(str(tmp_path / 'run'))
        assert [int(r['iteration']) for r in rows] == list(range(trainer.iteration))
    finally:
        trainer.close()
    assert _wait_gone([pid]) == []


def test_a_bad_evaluation_env_is_reported_in_one_line():
    with pytest.raises(ConfigError, match=r"^env.id: cannot make 'logo_agent/Nope-v0'"):
        EvaluationWorker('logo_agent/Nope-v0')
    worker = EvaluationWorker(KINEMATIC, {'reward': 'shaped'})  # raises in the worker
    try:
        with pytest.raises(EnvWorkerError, match=r'^logo_agent/KinematicWaypoint-v0: '
                           r'evaluation worker \(pid \d+\): ValueError: reward: expected'):
            worker.submit(Policy(3, 15, True, (8,)), RunningMeanStd(3), 1, 0)
        pid = worker.process.pid
    finally:
        worker.close()
    assert _wait_gone([pid]) == []
