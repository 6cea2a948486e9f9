#!/usr/bin/env python3
"""Measure how much the episodes that end inside a batch over-weight short ones.

The trainer starts fresh episodes with every batch of T steps per env, and delta_k and
``train_return`` average the episodes that end inside it; an episode still running at the
cut is not counted, and a long episode is more likely to be cut. This script measures the
difference on a config's own policy as it trains: at each iteration it collects a batch as
the trainer does, then keeps stepping the same envs (the same policy, no update) until
every episode the batch started has ended, and compares

* ``ended``: the mean training-env return (and length) of the episodes that ended inside
  the batch (what delta_k and ``train_return`` use);
* ``started``: the mean over every episode the batch started, each finished (what the
  authors' sampler averages: it finishes every episode it starts).

Usage (after ``source scripts/env.sh``)::

    OMP_NUM_THREADS=1 python benchmarks/episode_bias.py \
        config/experiments/mujoco_hopper_bc_trpo.yaml --iterations 3 \
        --set guidance.path=/path/to/Hopper.npz

writes ``benchmarks/results/episode_bias_<config>.json`` and prints a table.
"""
import argparse
import json
import logging
import math
import os
import tempfile
import time
from typing import Dict, List

from logo_agent.core.config import load_config
from logo_agent.core.policies import limit_torch_threads
from logo_agent.training.rollout import collect_steps
from logo_agent.training.trainer import Trainer
import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LOG = logging.getLogger('episode_bias')


def measure(trainer: Trainer, seed: int, horizon: int) -> Dict[str, float]:
    """Collect one batch as the trainer does; finish its cut episodes; compare the means."""
    rollout, policy, rms = trainer.rollout, trainer.learner.policy, trainer.obs_rms
    per_env = trainer.steps_per_env
    rollout.reseed(seed)
    gen = torch.Generator().manual_seed(seed)
    vec = rollout.vec
    steps = collect_steps(vec, rollout.obs, rollout.episode_return, policy, rms, per_env, gen)
    ended = [(t, i, r) for t, i, r in steps.ended]
    starts = np.zeros(rollout.num_envs, dtype=int)
    lengths_in: List[int] = []
    for t, i, _ in ended:
        lengths_in.append(t + 1 - starts[i])
        starts[i] = t + 1
    running = [i for i in range(rollout.num_envs) if starts[i] < per_env]
    tail = collect_steps(vec, steps.obs, steps.episode_return, policy, rms, horizon, gen)
    finished: Dict[int, tuple] = {}
    for t, i, r in tail.ended:
        if i in running and i not in finished:
            finished[i] = (r, per_env - starts[i] + t + 1)
    if len(finished) != len(running):
        LOG.warning('%d cut episodes did not end within %d more steps',
                    len(running) - len(finished), horizon)
    r_in = [r for _, _, r in ended]
    r_all = r_in + [r for r, _ in finished.values()]
    l_all = lengths_in + [n for _, n in finished.values()]
    return {'episodes_ended': len(r_in), 'episodes_started': len(r_all),
            'return_ended': float(np.mean(r_in)) if r_in else math.nan,
            'return_started': float(np.mean(r_all)) if r_all else math.nan,
            'length_ended': float(np.mean(lengths_in)) if lengths_in else math.nan,
            'length_started': float(np.mean(l_all)) if l_all else math.nan}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('config')
    parser.add_argument('--iterations', type=int, default=3)
    parser.add_argument('--horizon', type=int, default=1000,
                        help='the time limit: the longest an episode can run on')
    parser.add_argument('--set', action='append', default=[], dest='overrides')
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format='%(message)s')
    limit_torch_threads()
    cfg = load_config(args.config, args.overrides + ['train.progress=false',
                                                     'train.tensorboard=false',
                                                     'train.plot=false'])
    rows = []
    t0 = time.process_time()
    with tempfile.TemporaryDirectory() as run_dir:
        trainer = Trainer(cfg, os.path.join(run_dir, 'run'))
        try:
            for k in range(args.iterations + 1):
                row = dict(iteration=k, **measure(trainer, 10_000 + k, args.horizon))
                rows.append(row)
                LOG.info('%s', row)
                if k < args.iterations:
                    trainer.iterate()
        finally:
            trainer.close()
    cpu = time.process_time() - t0
    name = os.path.splitext(os.path.basename(args.config))[0]
    out = os.path.join(ROOT, 'benchmarks', 'results', f'episode_bias_{name}.json')
    with open(out, 'w', encoding='utf-8') as f:
        json.dump({'config': name, 'overrides': args.overrides, 'cpu_seconds': cpu,
                   'batch_size': cfg.train.batch_size, 'num_envs': cfg.env.num_envs,
                   'rows': rows}, f, indent=1)
    print('| iteration | episodes ended / started | return ended | return started | '
          'length ended | length started |')
    print('|---|---|---|---|---|---|')
    for r in rows:
        print(f"| {r['iteration']} | {r['episodes_ended']} / {r['episodes_started']} | "
              f"{r['return_ended']:.3f} | {r['return_started']:.3f} | "
              f"{r['length_ended']:.0f} | {r['length_started']:.0f} |")
    print(f'CPU {cpu:.0f} s; {out}')


if __name__ == '__main__':
    main()
