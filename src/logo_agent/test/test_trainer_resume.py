"""Hardening: a learner killed with SIGKILL (mid-iteration and inside a checkpoint write).

A short LOGO run (kinematic waypoint task, known pi_b) is killed repeatedly: at seeded random
times, and at the moment a checkpoint's temporary file exists (i.e. inside the atomic write
window, observed from outside by polling the checkpoint directory; no hook in the product).
After each kill ``checkpoints/latest.pt`` must load, the run must have lost at most the
iteration in progress, and ``logo train RUN --resume`` must continue from it with the stored
config. At the end ``metrics.csv`` holds every iteration exactly once. The run evaluates in
the evaluation worker (``train.eval_worker``).
"""
import csv
import os
from pathlib import Path
import signal
import sys
import time

from demo_recorder.recipe import start_process, stop_processes
from logo_agent.core.checkpoint import load_checkpoint
import numpy as np
import pytest
import yaml

ITERATIONS = 14
SEED = 7
PRETRAINED = Path(__file__).resolve().parents[1] / 'logo_agent' / 'pretrained' / \
    'waypoint_behavior.pt'


def _config(path: Path) -> Path:
    path.write_text(yaml.safe_dump({
        'name': 'harden_resume',
        'env': {'id': 'logo_agent/KinematicWaypoint-v0', 'kwargs': {'reward': 'sparse'},
                'num_envs': 2, 'task': 'waypoint'},
        'algorithm': {'name': 'logo', 'value_iters': 5},
        'guidance': {'type': 'policy', 'checkpoint': str(PRETRAINED), 'delta_0': 0.01},
        # The evaluation worker: iteration k's row and checkpoints are written while k + 1
        # already runs, the path with most to lose in a kill.
        'train': {'iterations': ITERATIONS, 'batch_size': 256, 'eval_episodes': 1,
                  'tensorboard': False, 'plot': False, 'progress': False, 'seed': 3,
                  'eval_worker': True},
    }))
    return path


def _start(args, log):
    return start_process([sys.executable, '-m', 'logo_agent.cli', 'train', *args], log,
                         env={'OMP_NUM_THREADS': '1'})


def _rows(run: Path):
    with open(run / 'metrics.csv', encoding='utf-8') as f:
        return [int(r['iteration']) for r in csv.DictReader(f)]


def _latest_iteration(run: Path) -> int:
    obj = load_checkpoint(run / 'checkpoints' / 'latest.pt')
    assert obj['trainer']['iteration'] == obj['meta']['iteration']
    return int(obj['trainer']['iteration'])


def _pending(ckpt: Path, stale: set) -> set:
    try:
        return {n for n in os.listdir(ckpt) if n.startswith('.tmp-')} - stale
    except FileNotFoundError:
        return set()


def _wait_for_tmp(ckpt: Path, proc, stale: set, timeout: float) -> bool:
    """Poll until a new checkpoint temporary file exists (a write in progress)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and proc.poll() is None:
        if _pending(ckpt, stale):
            return True
        time.sleep(0.0005)
    return False


def _wait_for_tmp_gone(ckpt: Path, proc, stale: set, timeout: float) -> None:
    """Poll until the write finished (its temporary file was renamed onto the target)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and proc.poll() is None:
        if not _pending(ckpt, stale):
            return
        time.sleep(0.0002)


def _wait_for_latest(ckpt: Path, proc, timeout: float) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end and proc.poll() is None:
        if (ckpt / 'latest.pt').exists():
            return
        time.sleep(0.02)


@pytest.mark.timeout(240) if hasattr(pytest.mark, 'timeout') else (lambda f: f)
def test_sigkill_during_iterations_and_checkpoint_writes_resumes_without_loss(tmp_path):
    cfg = _config(tmp_path / 'cfg.yaml')
    run = tmp_path / 'run'
    ckpt = run / 'checkpoints'
    rng = np.random.default_rng(SEED)
    log = tmp_path / 'train.log'
    plan = ['write', 'after_write', 'random', 'write', 'after_write', 'random', 'after_write']
    proc = _start([str(cfg), '--run-dir', str(run)], log)
    resumed_from = []
    in_write_kills = 0
    stale = set()
    try:
        for kind in plan:
            _wait_for_latest(ckpt, proc, 120)
            assert proc.poll() is None, (tmp_path / 'train.log').read_text()[-2000:]
            if kind == 'write':
                hit = _wait_for_tmp(ckpt, proc, stale, 60)
                in_write_kills += hit
            elif kind == 'after_write':  # just after os.replace: latest.pt is the new one
                if _wait_for_tmp(ckpt, proc, stale, 60):
                    _wait_for_tmp_gone(ckpt, proc, stale, 10)
            else:
                time.sleep(float(rng.uniform(0.05, 1.5)))
            if proc.poll() is not None:
                break  # finished early: nothing left to kill
            proc.send_signal(signal.SIGKILL)
            proc.wait(30)
            stale |= _pending(ckpt, stale)  # left by a write the kill interrupted
            done = _rows(run)
            latest = _latest_iteration(run)  # the checkpoint is complete and loads
            # at most the iteration in progress is lost, and no row is ahead of latest + 1
            assert done == list(range(len(done))), done
            assert latest >= len(done) - 1 and latest <= len(done), (latest, done)
            resumed_from.append(latest)
            proc = _start([str(run), '--resume'], log)
        assert proc.wait(240) == 0, (tmp_path / 'train.log').read_text()[-3000:]
    finally:
        stop_processes([proc], signal.SIGKILL)
    assert in_write_kills >= 2, 'the checkpoint write window was not observed'
    assert len(resumed_from) >= 3 and resumed_from == sorted(resumed_from)
    assert _rows(run) == list(range(ITERATIONS))
    assert _latest_iteration(run) == ITERATIONS
    stored = yaml.safe_load((run / 'config.yaml').read_text())
    assert stored['train']['iterations'] == ITERATIONS and stored['name'] == 'harden_resume'
    # the temporary files of interrupted writes are gone after resuming; nothing else appears
    assert sorted(os.listdir(ckpt)) == ['best.pt', 'latest.pt']
