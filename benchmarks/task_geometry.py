#!/usr/bin/env python3
"""Which waypoint geometry: the paper's (waypoints to the robot's left) or every waypoint ahead.

The waypoint task draws x_w ~ U[-1, 1], y_w = 1 in its own frame. With the robot starting at
the origin facing +x (``start_pose: [0, 0, 0]``, the paper's grid laid out on the robot's base
link, and the shipped default) the waypoints lie 45 to 135 degrees to its left, up to a metre
behind it; facing +y (``[0, 0, pi/2]``) every waypoint lies within 45 degrees ahead. This
benchmark trains sparse TRPO and LOGO (known behavior policy) on both, over the same seeds and
budget, and compares their sample efficiency from each run's metrics.csv:

* steps until a seed's training success first reaches 90% (censored at the budget);
* the area under its training success curve (0..1).

Each figure is the interquartile mean over seeds with its 95% stratified-bootstrap interval,
and each comparison the interval of the difference (``logo_agent.experiments.stats``)::

    OMP_NUM_THREADS=1 python benchmarks/task_geometry.py run --seeds 0-9 --jobs 2 \
        --runs-dir /work/runs/geometry
    python benchmarks/task_geometry.py summary --runs-dir /work/runs/geometry

``run`` resumes unfinished runs and skips finished ones. The heading-+y runs use their own
behavior policy (``--ahead-behavior``: a checkpoint trained on that geometry, as the paper's
pipeline trains its own). ``summary`` writes ``benchmarks/results/task_geometry.json`` and
``task_geometry.md``.
"""
import argparse
import concurrent.futures
import json
import math
import os
import sys
from typing import Dict, List, Optional

from logo_agent.core.config import load_config
from logo_agent.core.fileio import write_text
from logo_agent.experiments import stats
from logo_agent.experiments.plan import parse_seeds
from logo_agent.training.rundir import read_metrics
from logo_agent.training.trainer import train

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, 'benchmarks', 'results')
GEOMETRIES = {'paper': [0.0, 0.0, 0.0], 'ahead': [0.0, 0.0, math.pi / 2]}
METHODS = {'trpo': 'trpo_waypoint.yaml', 'logo': 'logo_waypoint.yaml'}


def _overrides(geometry: str, method: str, seed: int, iterations: int,
               ahead_behavior: Optional[str]) -> List[str]:
    sets = [f'train.seed={seed}', f'train.iterations={iterations}',
            f'train.eval_every={iterations}', 'train.eval_episodes=20', 'train.progress=false']
    if geometry != 'paper':
        sets.append('env.kwargs.task_overrides={start_pose: %s}' % GEOMETRIES[geometry])
        if method == 'logo':
            if not ahead_behavior:
                raise SystemExit('task_geometry: --ahead-behavior CHECKPOINT is needed for LOGO '
                                 'facing +y (a behavior policy trained on that geometry)')
            sets.append(f'guidance.checkpoint={ahead_behavior}')
    return sets


def _job(runs_dir: str, geometry: str, method: str, seed: int, iterations: int,
         ahead_behavior: Optional[str]) -> str:
    run = os.path.join(runs_dir, f'{geometry}-{method}-{seed}')
    if len(_rows(run)) >= iterations:
        return f'{run}: done'
    cfg = load_config(os.path.join(ROOT, 'config', 'experiments', METHODS[method]),
                      _overrides(geometry, method, seed, iterations, ahead_behavior))
    train(cfg, run, resume=os.path.isfile(os.path.join(run, 'checkpoints', 'latest.pt')))
    return f'{run}: trained'


def _rows(run: str) -> List[Dict[str, float]]:
    return read_metrics(run)


def cmd_run(args: argparse.Namespace) -> int:
    jobs = [(g, m, s) for s in parse_seeds(args.seeds) for g in args.geometries
            for m in args.methods]
    with concurrent.futures.ProcessPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(_job, args.runs_dir, g, m, s, args.iterations,
                               args.ahead_behavior) for g, m, s in jobs]
        for future in concurrent.futures.as_completed(futures):
            print(future.result(), flush=True)
    return 0


def _cell(values: List[float], fmt: str) -> Dict[str, object]:
    estimate, low, high = stats.interval(values)
    return {'iqm': estimate, 'ci': [low, high], 'text': f'{fmt.format(estimate)} '
            f'[{fmt.format(low)}, {fmt.format(high)}]'}


def cmd_summary(args: argparse.Namespace) -> int:
    out: Dict[str, object] = {'iterations': args.iterations, 'batch_size': 2048,
                              'note': args.note, 'methods': {}, 'comparisons': {}}
    per: Dict[tuple, Dict[str, list]] = {}
    for g in GEOMETRIES:
        for m in METHODS:
            steps, auc, final, seeds, never = [], [], [], [], 0
            for s in range(1000):
                rows = _rows(os.path.join(args.runs_dir, f'{g}-{m}-{s}'))[:args.iterations]
                if len(rows) < args.iterations:
                    continue
                eff = stats.sample_efficiency(rows)
                steps.append(eff.steps_to_threshold)
                auc.append(eff.auc)
                never += int(eff.censored)
                final.append(float(rows[-1].get('eval_success_rate', math.nan)))
                seeds.append(s)
            if not seeds:
                continue
            per[(g, m)] = {'steps': steps, 'auc': auc}
            out['methods'][f'{g}/{m}'] = {
                'seeds': seeds, 'steps_to_90': _cell(steps, '{:.0f}'),
                'never_reached': never,
                'auc': _cell(auc, '{:.3f}'), 'final_eval_success': final}
    for g in GEOMETRIES:
        if (g, 'trpo') in per and (g, 'logo') in per:
            est, low, high = stats.difference_interval(per[(g, 'trpo')]['steps'],
                                                       per[(g, 'logo')]['steps'])
            out['comparisons'][f'{g}: TRPO - LOGO steps to 90%'] = [est, low, high]
    for m in METHODS:
        if ('ahead', m) in per and ('paper', m) in per:
            est, low, high = stats.difference_interval(per[('ahead', m)]['auc'],
                                                       per[('paper', m)]['auc'])
            out['comparisons'][f'{m}: AUC ahead - paper'] = [est, low, high]
    write_text(os.path.join(RESULTS, 'task_geometry.json'), json.dumps(out, indent=1) + '\n')
    lines = ["# Waypoint geometry: the paper's (to the left) against every waypoint ahead", '',
             'Generated by `python benchmarks/task_geometry.py summary` from '
             '`benchmarks/results/task_geometry.json`. Sparse reward, '
             f'{args.iterations} iterations of 2048 PyBullet steps per run; IQM over seeds '
             '[95% stratified-bootstrap interval].' + (f' {args.note}' if args.note else ''),
             '',
             '| geometry | method | seeds | steps to 90% training success | never reached '
             '| area under the success curve |', '|---|---|---:|---:|---:|---:|']
    for key, row in out['methods'].items():
        g, m = key.split('/')
        lines.append(f"| {g} | {m} | {len(row['seeds'])} | {row['steps_to_90']['text']} | "
                     f"{row['never_reached']} | {row['auc']['text']} |")
    lines += ['', '| comparison | estimate [95% interval] |', '|---|---|']
    for name, (est, low, high) in out['comparisons'].items():
        fmt = '{:.0f}' if 'steps' in name else '{:.3f}'
        lines.append(f'| {name} | {fmt.format(est)} [{fmt.format(low)}, {fmt.format(high)}] |')
    write_text(os.path.join(RESULTS, 'task_geometry.md'), '\n'.join(lines) + '\n')
    print('\n'.join(lines))
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    run = sub.add_parser('run', help='train the runs (resumes)')
    run.add_argument('--seeds', default='0-9')
    run.add_argument('--geometries', nargs='+', default=list(GEOMETRIES), choices=GEOMETRIES)
    run.add_argument('--methods', nargs='+', default=list(METHODS), choices=METHODS)
    run.add_argument('--ahead-behavior', default=None)
    run.add_argument('--jobs', type=int, default=2)
    for p in (run, sub.add_parser('summary', help='write the table')):
        p.add_argument('--runs-dir', default=os.path.join(ROOT, 'runs', 'geometry'))
        p.add_argument('--iterations', type=int, default=20)
    sub.choices['summary'].add_argument('--note', default='', help='a line on the runs')
    args = parser.parse_args(argv)
    return cmd_run(args) if args.command == 'run' else cmd_summary(args)


if __name__ == '__main__':
    sys.exit(main())
