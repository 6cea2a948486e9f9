#!/usr/bin/env python3
"""Wall time of one full LOGO update vs sb3-contrib TRPO ``train()``, same batch, one process.

Batch: 5000 samples of DelayedInvertedDoublePendulum-v5 (LOGO) / InvertedDoublePendulum-v5
(sb3-contrib; same observation and action spaces), or with ``--task hopper`` of SparseHopper-v5
/ Hopper-v5; policy and value nets 128x128 tanh for both. One LOGO update = discriminator step
+ TRPO improvement step (CG on Fisher-vector products, line search) + guidance step (the same)
+ the V_C and V_R fits (L-BFGS), i.e. ``Learner.update``. sb3-contrib's ``train()`` is its TRPO
step + 10 critic epochs of 128-sample minibatches (its defaults). Both are timed on the same
collected buffer, interleaved repeats; min and median reported (min = the least disturbed by
other load on a shared machine). One torch thread (``OMP_NUM_THREADS=1``,
``torch.set_num_threads``); LOGO's two value fits run on their own Python threads beside its
trust-region steps (``algorithm.overlap_value_fits``, the default; "serial fits" without),
so it uses a second core, and sb3-contrib is also timed with two torch threads, its own way
of using a second core.

``--profile``: instead, cProfile one update per dtype (after a warm-up) and write the stages
and the top functions to benchmarks/results/update_profile.md (``--profile-out``).

Usage (after ``source scripts/env.sh``):
``nice -n 5 python benchmarks/update_speed.py [--task idp|hopper] [--repeats 7] [--profile]``.
Writes benchmarks/results/update_speed.json (``update_speed_hopper.json``) and prints a table.
"""
import argparse
import copy
import cProfile
import os
import platform
import pstats
import statistics
import subprocess
import sys
import time
from typing import Callable, Dict, List, Optional, Tuple

os.environ['OMP_NUM_THREADS'] = '1'  # before torch starts its thread pool

from logo_agent.algo.logo import Learner  # noqa: E402
from logo_agent.core.config import AlgoConfig, GuidanceConfig  # noqa: E402
from logo_agent.core.demos import load_demonstrations  # noqa: E402
from logo_agent.core.fileio import write_json, write_text  # noqa: E402
from logo_agent.core.policies import RunningMeanStd  # noqa: E402
from logo_agent.training.rollout import VectorRollout  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, 'benchmarks', 'results')

BATCH = 5000
IDP_DEMOS = os.path.join(RESULTS, 'idp_behavior_demos.npz')
#: task -> (LOGO env, sb3 env with the same spaces, num_envs)
TASKS = {'idp': ('DelayedInvertedDoublePendulum-v5', 'InvertedDoublePendulum-v5', 5),
         'hopper': ('SparseHopper-v5', 'Hopper-v5', 8)}
#: Stages of one update, by the function that runs them (cProfile cumulative time).
STAGES = [('discriminator step', 'train_step'), ('advantages (GAE)', '_advantages'),
          ('trust-region steps (both)', 'trust_region_step'),
          ('  conjugate gradient', 'conjugate_gradient'),
          ('  Fisher-vector products', 'fvp'), ('  line searches', 'line_search'),
          ('value fits V_C + V_R (L-BFGS)', 'fit_value'),
          ('  loss + gradient evaluations', 'closure')]


def demonstrations(task: str, obs_dim: int, act_dim: int) -> Tuple[np.ndarray, np.ndarray]:
    """Return IDP's behavior demonstrations, or Gaussian stand-ins of Hopper's shapes.

    The discriminator step costs the same whatever the numbers are.
    """
    if task == 'idp':
        return load_demonstrations(IDP_DEMOS)
    rng = np.random.default_rng(0)
    return rng.normal(size=(BATCH, obs_dim)), rng.uniform(-1, 1, size=(BATCH, act_dim))


def make_logo(task: str, dtype: str, fvp: str, value_iters: int = 25, overlap: bool = True,
              direction_dtype: Optional[str] = None
              ) -> Tuple[Callable[[], float], Learner, object]:
    """Return (a function timing one LOGO update on a fixed batch (s), the learner, the batch)."""
    env_id, _, num_envs = TASKS[task]
    rollout = VectorRollout(env_id, {}, num_envs, seed=0)
    obs_dim = rollout.obs.shape[1]
    act_dim = rollout.space.shape[0]
    rms = RunningMeanStd(obs_dim)
    demos = demonstrations(task, obs_dim, act_dim)
    torch.manual_seed(0)
    learner = Learner(obs_dim, act_dim, False,
                      AlgoConfig(dtype=dtype, fvp=fvp, value_iters=value_iters,
                                 overlap_value_fits=overlap, direction_dtype=direction_dtype),
                      GuidanceConfig(type='demonstrations', path='unused'), rms,
                      demonstrations=demos)
    batch, _, _ = rollout.collect(learner.policy, rms, BATCH // num_envs, torch.Generator())
    rollout.close()

    def run() -> float:
        trial = copy.deepcopy(learner)  # every repeat starts from the same state (untimed)
        t0 = time.perf_counter()
        stats = trial.update(batch, delta_k=0.2)
        elapsed = time.perf_counter() - t0
        assert 'guide_kl' in stats
        return elapsed
    return run, learner, batch


def sb3_train_timer(env, batch: int, hidden=(128, 128)) -> Callable[[], float]:
    """Return a function timing sb3-contrib ``TRPO.train()`` on one buffer of ``env`` (seconds).

    The buffer holds ``batch`` steps; policy and value are tanh MLPs of ``hidden``, as LOGO's.
    """
    from sb3_contrib import TRPO  # optional benchmark dependencies (requirements-dev)
    from stable_baselines3.common.logger import Logger

    arch = [int(h) for h in hidden]
    model = TRPO('MlpPolicy', env, n_steps=batch, seed=0, verbose=0, device='cpu',
                 policy_kwargs={'net_arch': {'pi': arch, 'vf': arch},
                                'activation_fn': torch.nn.Tanh})
    model.set_logger(Logger(None, []))  # configure(None) would make a /tmp/SB3-* dir
    model.learn(total_timesteps=batch)  # collects one buffer and runs one train()

    def run() -> float:
        t0 = time.perf_counter()
        model.train()
        return time.perf_counter() - t0
    return run


def make_sb3(task: str, threads: int = 1) -> Callable[[], float]:
    """Return a function timing sb3-contrib TRPO.train() on its buffer (seconds).

    ``threads``: torch's intra-op threads while it trains (1 elsewhere in this benchmark).
    """
    import gymnasium  # optional benchmark dependency (requirements-dev)
    timer = sb3_train_timer(gymnasium.make(TASKS[task][1]), BATCH)

    def run() -> float:
        torch.set_num_threads(threads)
        try:
            return timer()
        finally:
            torch.set_num_threads(1)
    return run


PROFILE_HEADER = '''# Where one LOGO update spends its time

Written by `python benchmarks/update_speed.py --profile` (cProfile, the standard-library
deterministic profiler; one update after a warm-up, batch 5000, the 128x128 tanh networks,
one torch thread, guidance step with delta_k 0.2, the value fits in turn rather than on threads
of their own, so that the profiler sees them). `idp`: DelayedInvertedDoublePendulum-v5
batch (9 observations, 1 action); `hopper`: SparseHopper-v5 batch (11 observations, 3
actions). cProfile adds overhead per Python call, so shares matter, not the absolute times.
Machine load (`uptime`) when written: `{uptime}`; torch {torch}.

'''


def profile_update(task: str, dtype: str, top: int) -> str:
    """Markdown: the stages and the ``top`` functions (own time) of one cProfiled update."""
    # The value fits in the caller's thread: cProfile sees only the thread it runs in.
    run, learner, batch = make_logo(task, dtype, 'analytic', overlap=False)
    run()  # warm-up
    wall = min(run() for _ in range(3))
    trial = copy.deepcopy(learner)
    prof = cProfile.Profile()
    prof.enable()
    trial.update(batch, delta_k=0.2)
    prof.disable()
    stats = pstats.Stats(prof)
    total = max(v[3] for v in stats.stats.values())  # the update's cumulative time
    lines = [f'### {task}, {dtype}: one update {wall:.3f} s (min of 3, unprofiled); '
             f'{total:.3f} s under cProfile', '', '| stage | calls | cumulative s | share |',
             '|---|---|---|---|']
    for label, func in STAGES:
        hits = [(v[1], v[3]) for (_, _, name), v in stats.stats.items() if name == func]
        if hits:
            calls, cum = sum(h[0] for h in hits), max(h[1] for h in hits)
            lines.append(f'| {label} | {calls} | {cum:.3f} | {cum / total:.0%} |')
    lines += ['', f'Top {top} functions by own time:', '', '| function | calls | own s | '
              'cumulative s |', '|---|---|---|---|']
    ranked = sorted(stats.stats.items(), key=lambda kv: kv[1][2], reverse=True)[:top]
    for (path, line, name), v in ranked:
        where = f'{os.path.basename(path)}:{line}' if line else '~'
        lines.append(f'| `{name}` ({where}) | {v[1]} | {v[2]:.3f} | {v[3]:.3f} |')
    return '\n'.join(lines) + '\n'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--task', choices=sorted(TASKS), default='idp')
    parser.add_argument('--repeats', type=int, default=7)
    parser.add_argument('--value-iters', type=int, nargs='+', default=[25],
                        help='L-BFGS iterations per value fit; one variant each (float32)')
    parser.add_argument('--out', default=None, help='JSON result (default '
                        'benchmarks/results/update_speed[_hopper].json)')
    parser.add_argument('--profile', action='store_true',
                        help='cProfile one update per dtype for both tasks instead')
    parser.add_argument('--profile-out', default=os.path.join(RESULTS, 'update_profile.md'))
    parser.add_argument('--top', type=int, default=12)
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.profile:
        uptime = subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()
        parts = [profile_update(task, dtype, args.top)
                 for task in ('idp', 'hopper') for dtype in ('float32', 'float64')]
        write_text(args.profile_out, PROFILE_HEADER.format(uptime=uptime, torch=torch.__version__)
                   + '\n'.join(parts))
        print(f'wrote {args.profile_out}')
        return 0
    base_name = 'sb3-contrib TRPO train() float32'
    fns: Dict[str, Callable[[], float]] = {
        base_name: make_sb3(args.task),
        f'{base_name}, 2 torch threads': make_sb3(args.task, threads=2)}
    for dtype in ('float64', 'float32'):
        fns[f'LOGO update {dtype} serial fits'] = make_logo(
            args.task, dtype, 'analytic', overlap=False)[0]
        fns[f'LOGO update {dtype}'] = make_logo(args.task, dtype, 'analytic')[0]
    fns['LOGO update float32, direction float64'] = make_logo(
        args.task, 'float32', 'analytic', direction_dtype='float64')[0]
    for iters in args.value_iters:
        if iters != 25:
            fns[f'LOGO update float32 value_iters={iters}'] = make_logo(
                args.task, 'float32', 'analytic', iters)[0]
    for fn in fns.values():  # warm-up
        fn()
    times: Dict[str, List[float]] = {name: [] for name in fns}
    for _ in range(args.repeats):  # interleaved, so load changes hit every variant alike
        for name, fn in fns.items():
            times[name].append(fn())
    base_min, base_med = min(times[base_name]), statistics.median(times[base_name])
    results = {'task': args.task, 'batch': BATCH, 'repeats': args.repeats,
               'torch': torch.__version__, 'machine': platform.machine(),
               'cpu_count': os.cpu_count(), 'load_avg_1min_at_end': os.getloadavg()[0],
               'variants': {}}
    print(f"{'what':<42} {'min s':>7} {'median s':>9} {'ratio(min)':>11} {'ratio(med)':>11}")
    for name, t in times.items():
        mn, md = min(t), statistics.median(t)
        results['variants'][name] = {'min_s': mn, 'median_s': md, 'all_s': t,
                                     'ratio_min': mn / base_min, 'ratio_median': md / base_med}
        print(f'{name:<42} {mn:>7.3f} {md:>9.3f} {mn / base_min:>11.2f} {md / base_med:>11.2f}')
    default = results['variants']['LOGO update float32']
    results['ratio_default_min'] = default['ratio_min']
    results['ratio_default_median'] = default['ratio_median']
    # Against sb3 at its best on this machine (one or two torch threads).
    best_sb3 = min(min(times[base_name]), min(times[f'{base_name}, 2 torch threads']))
    results['ratio_default_vs_best_sb3_min'] = default['min_s'] / best_sb3
    print('LOGO float32 (fits on their own threads) / sb3 at its best: '
          f"{results['ratio_default_vs_best_sb3_min']:.2f} (min)")
    out = args.out or os.path.join(
        RESULTS, 'update_speed.json' if args.task == 'idp' else f'update_speed_{args.task}.json')
    write_json(out, results, indent=2)
    return 0


if __name__ == '__main__':
    sys.exit(main())
