#!/usr/bin/env python3
"""Delayed InvertedDoublePendulum-v5: LOGO ablations of the normaliser and the line search.

Conditions (``config/experiments/mujoco_idp_logo.yaml``, 40 iterations x 5000 steps, our
behavior demonstrations, unless said otherwise):

  logo_norm_obs     algorithm.normalize_obs true, line_search ours
  logo_raw_obs      algorithm.normalize_obs false (raw observations, as the authors' code)
  logo_official_ls  normalize_obs true, line_search official, backtrack_coeff 0.5 (the
                    authors' acceptance rule and backtracking)
  logo_official_ls_raw_obs  the same with normalize_obs false (the authors' whole setting)
  dapg              mujoco_idp_dapg.yaml, normalize_obs false (reference)
  trpo              mujoco_idp_trpo.yaml, normalize_obs false (sparse TRPO, reference)

Usage (after ``source scripts/env.sh``)::

    OMP_NUM_THREADS=1 nice -n 10 python benchmarks/idp_ablations.py run logo_raw_obs 0 1 2
    python benchmarks/idp_ablations.py summary        # writes results/idp_ablations.{csv,md}

``run`` resumes an unfinished run directory and skips a finished one. The summary reads every
``<runs-dir>/<condition>_s<seed>/metrics.csv`` it finds. The dense expert's return on this
env is about 9350 (benchmarks/results/logo_idp.csv: best eval return of expert TRPO and LOGO).
"""
import argparse
import csv
import io
import math
import os
import sys

from logo_agent.core.config import load_config
from logo_agent.core.fileio import write_text
from logo_agent.training.rundir import read_metrics
from logo_agent.training.trainer import train
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXPERT_RETURN = 9350.0
CONDITIONS = {
    'logo_norm_obs': ('mujoco_idp_logo.yaml', ['algorithm.normalize_obs=true']),
    'logo_raw_obs': ('mujoco_idp_logo.yaml', ['algorithm.normalize_obs=false']),
    'logo_official_ls': ('mujoco_idp_logo.yaml', ['algorithm.normalize_obs=true',
                                                  'algorithm.line_search=official',
                                                  'algorithm.backtrack_coeff=0.5']),
    'logo_official_ls_raw_obs': ('mujoco_idp_logo.yaml', ['algorithm.normalize_obs=false',
                                                          'algorithm.line_search=official',
                                                          'algorithm.backtrack_coeff=0.5']),
    'logo_norm_obs_damping_0.1': ('mujoco_idp_logo.yaml', ['algorithm.normalize_obs=true',
                                                           'algorithm.damping=0.1']),
    'logo_raw_obs_damping_0.1': ('mujoco_idp_logo.yaml', ['algorithm.normalize_obs=false',
                                                          'algorithm.damping=0.1']),
    'dapg': ('mujoco_idp_dapg.yaml', ['algorithm.normalize_obs=false']),
    'trpo': ('mujoco_idp_trpo.yaml', ['algorithm.normalize_obs=false']),
}


def run(condition: str, seed: int, runs_dir: str) -> str:
    name, extra = CONDITIONS[condition]
    cfg = load_config(os.path.join(ROOT, 'config', 'experiments', name),
                      [f'train.seed={seed}', 'train.progress=false', *extra])
    run_dir = os.path.join(runs_dir, f'{condition}_s{seed}')
    if len(read_metrics(run_dir)) >= cfg.train.iterations:
        return run_dir
    resume = os.path.isfile(os.path.join(run_dir, 'checkpoints', 'latest.pt'))
    train(cfg, run_dir, resume=resume)
    return run_dir


def _rate(rows, key: str) -> float:
    vals = [r[key] for r in rows if math.isfinite(r.get(key, math.nan))]
    return float(np.mean(vals)) if vals else math.nan


def summary(runs_dir: str, out_dir: str) -> int:
    rows_out = []
    for condition in CONDITIONS:
        for entry in sorted(os.listdir(runs_dir)) if os.path.isdir(runs_dir) else []:
            if not entry.startswith(condition + '_s') or not entry[len(condition) + 2:].isdigit():
                continue
            rows = read_metrics(os.path.join(runs_dir, entry))
            evals = [r['eval_return'] for r in rows if math.isfinite(r['eval_return'])]
            if not evals:
                continue
            rows_out.append({
                'condition': condition, 'seed': int(entry[len(condition) + 2:]),
                'iterations': len(rows), 'env_steps': int(rows[-1]['env_steps']),
                'final_eval_return': evals[-1], 'best_eval_return': max(evals),
                'last5_eval_return': float(np.mean(evals[-5:])),
                'improve_accepted': _rate(rows, 'improve_accepted'),
                'guide_accepted': _rate(rows, 'guide_accepted'),
                'guide_kl': _rate(rows, 'guide_kl'), 'final_delta_k': rows[-1]['delta_k']})
    if not rows_out:
        print('no runs found in', runs_dir, file=sys.stderr)
        return 1
    buf = io.StringIO()
    writer = csv.DictWriter(buf, list(rows_out[0]))
    writer.writeheader()
    writer.writerows(rows_out)
    write_text(os.path.join(out_dir, 'idp_ablations.csv'), buf.getvalue())
    lines = ['| condition | seeds | iterations | final eval (% expert) | best eval (% expert) '
             '| last-5 eval | improve accepted | guide accepted | mean guide KL |',
             '|---|---|---|---|---|---|---|---|---|']
    for condition in CONDITIONS:
        rs = [r for r in rows_out if r['condition'] == condition]
        if not rs:
            continue

        def m(key: str) -> float:
            return float(np.mean([r[key] for r in rs]))
        lines.append(
            f"| {condition} | {','.join(str(r['seed']) for r in rs)} | "
            f"{min(r['iterations'] for r in rs)} | {m('final_eval_return'):.0f} "
            f"({100 * m('final_eval_return') / EXPERT_RETURN:.0f}%) | "
            f"{m('best_eval_return'):.0f} ({100 * m('best_eval_return') / EXPERT_RETURN:.0f}%) "
            f"| {m('last5_eval_return'):.0f} | {m('improve_accepted'):.2f} | "
            f"{m('guide_accepted'):.2f} | {m('guide_kl'):.3g} |")
    table = '\n'.join(lines) + '\n'
    print(table)
    write_text(os.path.join(out_dir, 'idp_ablations_table.md'), table)
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='cmd', required=True)
    p_run = sub.add_parser('run')
    p_run.add_argument('condition', choices=list(CONDITIONS))
    p_run.add_argument('seeds', type=int, nargs='+')
    sub.add_parser('summary')
    parser.add_argument('--runs-dir', default='/tmp/idp_ablations')
    parser.add_argument('--out', default=os.path.join(ROOT, 'benchmarks', 'results'))
    args = parser.parse_args()
    if args.cmd == 'run':
        for seed in args.seeds:
            print(run(args.condition, seed, args.runs_dir), flush=True)
        return 0
    return summary(args.runs_dir, args.out)


if __name__ == '__main__':
    sys.exit(main())
