#!/usr/bin/env python3
"""Wall time of one full LOGO update vs sb3-contrib TRPO ``train()``, same batch, one process.

Batch: 5000 samples of DelayedInvertedDoublePendulum-v5 (LOGO) / InvertedDoublePendulum-v5
(sb3-contrib; same observation and action spaces), policy and value nets 128x128 tanh for
both. One LOGO update = discriminator step + TRPO improvement step (V_R fit, CG, line search) +
guidance step (V_C fit, CG, line search), i.e. ``Learner.update``. sb3-contrib's ``train()``
is its TRPO step + 10 critic epochs of 128-sample minibatches (its defaults). Both are timed
on the same collected buffer, repeated, median reported. Single thread.

Usage (after ``source scripts/env.sh``):
``OMP_NUM_THREADS=1 nice -n 10 python benchmarks/update_speed.py [--repeats 5]``.
Writes benchmarks/results/update_speed.json and prints a table.
"""
import argparse
import copy
import json
import os
import platform
import statistics
import sys
import time

from logo_agent.algo.logo import Learner
from logo_agent.config import AlgoConfig, GuidanceConfig
from logo_agent.demos import load_demonstrations
from logo_agent.policies import RunningMeanStd
from logo_agent.trainer import VectorRollout
import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

BATCH = 5000
DEMOS = os.path.join(ROOT, 'benchmarks', 'results', 'idp_behavior_demos.npz')


def time_logo(dtype: str, fvp: str, repeats: int) -> list:
    rollout = VectorRollout('DelayedInvertedDoublePendulum-v5', {}, 5, seed=0)
    rms = RunningMeanStd(9)
    demos = load_demonstrations(DEMOS)
    torch.manual_seed(0)
    learner = Learner(9, 1, False, AlgoConfig(dtype=dtype, fvp=fvp),
                      GuidanceConfig(type='demonstrations', path=DEMOS), rms,
                      demonstrations=demos)
    rms.update(demos[0])
    batch, _, _ = rollout.collect(learner.policy, rms, BATCH // 5, torch.Generator())
    rollout.close()
    times = []
    for _ in range(repeats + 1):
        trial = copy.deepcopy(learner)
        t0 = time.perf_counter()
        stats = trial.update(batch, delta_k=0.2)
        times.append(time.perf_counter() - t0)
        assert 'guide_kl' in stats
    return times[1:]  # first call warms up allocators


def time_sb3(repeats: int) -> list:
    import gymnasium
    from sb3_contrib import TRPO
    from stable_baselines3.common.logger import configure

    env = gymnasium.make('InvertedDoublePendulum-v5')
    model = TRPO('MlpPolicy', env, n_steps=BATCH, seed=0, verbose=0, device='cpu',
                 policy_kwargs={'net_arch': {'pi': [128, 128], 'vf': [128, 128]},
                                'activation_fn': torch.nn.Tanh})
    model.set_logger(configure(None, []))
    model.learn(total_timesteps=BATCH)  # collects one buffer and runs one train()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.train()
        times.append(time.perf_counter() - t0)
    env.close()
    return times


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--out', default=os.path.join(ROOT, 'benchmarks', 'results',
                                                      'update_speed.json'))
    args = parser.parse_args()
    torch.set_num_threads(1)
    results = {'batch': BATCH, 'repeats': args.repeats, 'machine': platform.processor()
               or platform.machine(), 'torch': torch.__version__,
               'cpu_count': os.cpu_count(), 'load_avg_1min': os.getloadavg()[0]}
    sb3 = time_sb3(args.repeats)
    results['sb3_contrib_trpo_train_s'] = statistics.median(sb3)
    rows = [('sb3-contrib TRPO train() float32', statistics.median(sb3))]
    for dtype in ('float32', 'float64'):
        for fvp in ('analytic', 'hessian'):
            t = time_logo(dtype, fvp, args.repeats)
            key = f'logo_update_{dtype}_{fvp}_s'
            results[key] = statistics.median(t)
            rows.append((f'LOGO update {dtype} fvp={fvp}', statistics.median(t)))
    base = results['sb3_contrib_trpo_train_s']
    results['ratio_default'] = results['logo_update_float64_analytic_s'] / base
    print(f"{'what':<40} {'median s':>9} {'ratio':>7}")
    for name, t in rows:
        print(f'{name:<40} {t:>9.3f} {t / base:>7.2f}')
    with open(args.out, 'w') as f:
        json.dump(results, f, indent=2)
    np.set_printoptions()
    return 0


if __name__ == '__main__':
    sys.exit(main())
