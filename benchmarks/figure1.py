#!/usr/bin/env python3
"""The paper's Figure 1 on MuJoCo: sparse-reward LOGO against its baselines, at the paper's batch.

Tasks (``config/experiments/mujoco_<task>_<method>.yaml``): ``idp`` (DelayedInvertedDouble-
Pendulum-v5, batch 5000), ``hopper``, ``halfcheetah``, ``walker2d`` (Sparse*-v5, batch 20000).
Methods: ``logo``, ``logo_censored`` (Setting 2: the discriminator sees o(s) only), ``trpo``
(sparse), ``expert_trpo`` (dense: the reference), ``bc_trpo``, ``gail``, ``pofd``, ``dapg``,
and the ablation ``logo_norm_obs`` (``logo`` with ``algorithm.normalize_obs=true``). Every
run is evaluated on the dense ``-v5`` env (deterministic actions, ``train.eval_episodes``).

The budget is what fits: ``run`` takes ``--iterations N`` (default: the config's) and resumes
an unfinished run directory, so a longer budget later continues the same runs::

    OMP_NUM_THREADS=1 nice -n 10 python benchmarks/figure1.py run hopper logo 0 1 2 \
        --iterations 50 --runs-dir /work/runs/figure1
    python benchmarks/figure1.py summary --runs-dir /work/runs/figure1

``run ... --executor ray [--address HOST:PORT]`` trains the seeds as Ray tasks of 1 CPU each
(a local cluster, or the one at the address), each resuming its run directory under
``--runs-dir`` (alias ``--storage``: on several machines a path every node sees).

``summary`` writes, per task with runs, ``figure1_<task>.png`` (eval return against env
steps: mean over seeds, min-max band) and ``figure1_<task>_curves.csv``, and one table
``figure1.md`` / ``figure1.csv``: each method's mean eval return at the largest step count
every one of its seeds reached for every method of the task (the "equal steps" column), as a
percentage of the dense expert's at the same steps and of the behavior data's return, and
its interquartile mean over seeds with a 95% stratified-bootstrap interval
(``logo_agent.experiments.stats``, rliable).

Behavior data: IDP uses our own (``benchmarks/results/idp_behavior_demos.npz``, return about
340, as the paper's); Hopper, HalfCheetah and Walker2d use the LOGO authors' published
arrays, whose returns the paper states (table "Demonstration data details"), passed with
``--demos-dir`` (default: the configs' own paths).

Run directories can be lost (a machine replaced between chunks), so each run's evaluation
curve is also kept in the repository,
``benchmarks/results/figure1_runs/<task>/<method>_s<seed>.csv`` (``env_steps, eval_return,
train_return``): ``run`` writes it after every chunk, ``summary`` refreshes it from every run
directory it finds and reads it for runs whose directory is gone.
A run directory is needed only to continue training.

Variants: ``run --variant NAME --set KEY=VALUE ...`` trains with those overrides in
``<task>_NAME`` folders (runs and archive), and ``summary --variant NAME`` writes their
``figure1_NAME_table.md``, ``figure1_NAME.csv`` and ``figure1_<task>_NAME.png`` /
``_curves.csv``; the main table reads only the task folders.
"""
import argparse
import csv
import io
import math
import os
import sys
from typing import Dict, List, Sequence, Tuple

from logo_agent.core.config import load_config
from logo_agent.core.fileio import write_text
from logo_agent.experiments import stats
from logo_agent.training.rundir import load_run_config, read_metrics
from logo_agent.training.trainer import train
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: Where the runs' evaluation curves are kept beside the results (see the module docstring).
ARCHIVE = os.path.join(ROOT, 'benchmarks', 'results', 'figure1_runs')
ARCHIVE_COLUMNS = ('env_steps', 'eval_return', 'train_return')
TASKS = ('idp', 'hopper', 'halfcheetah', 'walker2d')
METHODS = {
    'logo': ('logo', []),
    'logo_censored': ('logo_censored', []),
    'trpo': ('trpo', []),
    'expert_trpo': ('expert_trpo', []),
    'bc_trpo': ('bc_trpo', []),
    'gail': ('gail', []),
    'pofd': ('pofd', []),
    'dapg': ('dapg', []),
    'logo_norm_obs': ('logo', ['algorithm.normalize_obs=true']),
}
#: Return of the behavior data each task's demonstrations come from.
BEHAVIOR_RETURN = {'idp': 340.0, 'hopper': 1369.81, 'halfcheetah': 2658.34,
                   'walker2d': 2449.21}
DEMO_FILES = {'hopper': 'Hopper.npz', 'halfcheetah': 'HalfCheetah.npz',
              'walker2d': 'Walker2d.npz'}


def folder_of(task: str, variant: str = '') -> str:
    """Return the runs' and the archive's folder of ``task`` (``<task>_<variant>``)."""
    return f'{task}_{variant}' if variant else task


def run(task: str, method: str, seed: int, runs_dir: str, iterations: int = 0,
        demos_dir: str = '', variant: str = '', settings: Sequence[str] = (),
        archive: str = ARCHIVE) -> str:
    """Train (or continue) one run; return its directory.

    ``variant`` keeps the run apart (``<task>_<variant>`` folders) and ``settings`` are its
    config overrides (``key=value``) on top of the method's config.
    """
    suffix, extra = METHODS[method]
    path = os.path.join(ROOT, 'config', 'experiments', f'mujoco_{task}_{suffix}.yaml')
    overrides = [f'train.seed={seed}', 'train.progress=false', *extra, *settings]
    if iterations:
        overrides.append(f'train.iterations={iterations}')
    if demos_dir and task in DEMO_FILES:
        cfg = load_config(path, overrides)
        if cfg.guidance.type == 'demonstrations' or cfg.algorithm.name in ('bc_trpo', 'dapg'):
            overrides.append(f'guidance.path={os.path.join(demos_dir, DEMO_FILES[task])}')
    cfg = load_config(path, overrides)
    folder = folder_of(task, variant)
    run_dir = os.path.join(runs_dir, folder, f'{method}_s{seed}')
    resume = os.path.isfile(os.path.join(run_dir, 'checkpoints', 'latest.pt'))
    if resume:  # a run goes on with the settings it started with (e.g. its dtype)
        cfg = load_run_config(run_dir, [f'train.iterations={cfg.train.iterations}'] +
                              [o for o in overrides if o.startswith('guidance.path=')])
    if len(read_metrics(run_dir)) >= cfg.train.iterations:
        return run_dir
    try:
        train(cfg, run_dir, resume=resume)
    finally:
        archive_run(run_dir, folder, f'{method}_s{seed}', archive)
    return run_dir


def archive_run(run_dir: str, task: str, name: str, archive: str = ARCHIVE) -> str:
    """Copy a run's evaluation curve into the archive; return the archived file's path.

    Only rows with an evaluation are kept. An archived curve is never replaced by a shorter
    one, so a run directory restarted from scratch cannot erase what an earlier one measured.
    """
    path = os.path.join(archive, task, f'{name}.csv')
    rows = [r for r in read_metrics(run_dir) if math.isfinite(r.get('eval_return', math.nan))]
    if not rows or len(rows) < len(read_archived(path)):
        return path
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(ARCHIVE_COLUMNS)
    for r in rows:
        w.writerow([int(r['env_steps'])]
                   + [f'{r.get(k, math.nan):.6g}' for k in ARCHIVE_COLUMNS[1:]])
    write_text(path, buf.getvalue())
    return path


def read_archived(path: str) -> List[Tuple[int, float]]:
    """Return the [(env_steps, eval_return), ...] of an archived curve ([] if absent)."""
    if not os.path.isfile(path):
        return []
    with open(path, encoding='utf-8') as f:
        return [(int(float(r['env_steps'])), float(r['eval_return']))
                for r in csv.DictReader(f) if math.isfinite(float(r['eval_return']))]


def load_runs(runs_dir: str, task: str, archive: str = ARCHIVE
              ) -> Dict[str, Dict[int, List[Tuple[int, float]]]]:
    """Return {method: {seed: [(env_steps, eval_return), ...]}} of the task's runs.

    Every run directory under ``runs_dir``/task is archived first; the curves are then read
    from the archive, which also holds the runs whose directories are gone.
    """
    base = os.path.join(runs_dir, task)
    for entry in sorted(os.listdir(base)) if os.path.isdir(base) else []:
        if os.path.isfile(os.path.join(base, entry, 'metrics.csv')):
            archive_run(os.path.join(base, entry), task, entry, archive)
    out: Dict[str, Dict[int, List[Tuple[int, float]]]] = {}
    folder = os.path.join(archive, task)
    for entry in sorted(os.listdir(folder)) if os.path.isdir(folder) else []:
        method, _, seed = entry[:-len('.csv')].rpartition('_s')
        if not entry.endswith('.csv') or method not in METHODS or not seed.isdigit():
            continue
        points = read_archived(os.path.join(folder, entry))
        if points:
            out.setdefault(method, {})[int(seed)] = points
    return out


def value_at(points: List[Tuple[int, float]], steps: int) -> float:
    """Return the last evaluation at or before ``steps`` (nan if none)."""
    before = [v for s, v in points if s <= steps]
    return before[-1] if before else math.nan


def _pct(value: float) -> str:
    """Format a percentage for the table: '-' without the reference runs (NaN)."""
    return f'{value:.0f}%' if math.isfinite(value) else '-'


def _count(value: float) -> str:
    """Format a count for the table: '-' where it is unknown (NaN)."""
    return '-' if isinstance(value, float) and math.isnan(value) else str(value)


def _median_steps(runs, target: float) -> float:
    """Median over seeds of the first env step whose evaluation reached ``target``.

    A seed that never reached it counts as infinite, so the median is finite only when most
    seeds got there.
    """
    if not math.isfinite(target):
        return math.nan
    firsts = [next((s for s, v in p if v >= target), math.inf) for p in runs]
    return float(np.median(firsts))


def summary(runs_dir: str, out_dir: str, archive: str = ARCHIVE, variant: str = '') -> int:
    """Write the figures, curves and table of the runs (of ``variant``'s folders if given)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    table: List[Dict[str, object]] = []
    for task in TASKS:
        folder = folder_of(task, variant)
        runs = load_runs(runs_dir, folder, archive)
        if not runs:
            continue
        equal = min(points[-1][0] for seeds in runs.values() for points in seeds.values())
        expert = runs.get('expert_trpo', {})
        expert_at = (float(np.mean([value_at(p, equal) for p in expert.values()]))
                     if expert else math.nan)
        target = 0.8 * expert_at  # "reaches 80% of the dense expert" (its return at `equal`)
        fig, ax = plt.subplots(figsize=(7, 4.5))
        curves_rows: Dict[int, Dict[str, float]] = {}
        for method in METHODS:
            seeds = runs.get(method)
            if not seeds:
                continue
            grid = sorted({s for p in seeds.values() for s, _ in p})
            values = np.array([[value_at(p, s) for s in grid] for p in seeds.values()])
            ok = np.isfinite(values).all(0)
            x = np.array(grid)[ok]
            ax.plot(x, values[:, ok].mean(0), label=f'{method} (n={len(seeds)})')
            ax.fill_between(x, values[:, ok].min(0), values[:, ok].max(0), alpha=0.15)
            for s, column in zip(grid, values.T):
                row = curves_rows.setdefault(s, {})
                for seed, v in zip(seeds, column):
                    row[f'{method}_s{seed}'] = v
            at = [value_at(p, equal) for p in seeds.values()]
            mean = float(np.mean(at))
            iqm = stats.summarize_values(at)
            table.append({
                'task': task, 'method': method, 'seeds': len(seeds),
                'max_steps': min(p[-1][0] for p in seeds.values()), 'equal_steps': equal,
                'return_at_equal_steps': mean, 'std': float(np.std(at)),
                # IQM over seeds with its 95% stratified-bootstrap interval (none from 1 seed).
                'iqm_at_equal_steps': iqm['iqm'],
                'ci_low': iqm['ci'][0] if iqm['ci'] else math.nan,
                'ci_high': iqm['ci'][1] if iqm['ci'] else math.nan,
                'pct_expert': 100.0 * mean / expert_at if expert_at else math.nan,
                'pct_behavior': 100.0 * mean / BEHAVIOR_RETURN[task],
                'last5_mean': float(np.mean([np.mean([v for _, v in p[-5:]])
                                             for p in seeds.values()])),
                'final_mean': float(np.mean([p[-1][1] for p in seeds.values()])),
                'best_mean': float(np.mean([max(v for _, v in p) for p in seeds.values()])),
                # Unknown (NaN) without expert runs to set the target, not 0.
                'seeds_reaching_80pct': sum(
                    1 for p in seeds.values() if any(v >= target for _, v in p))
                if math.isfinite(target) else math.nan,
                'median_steps_to_80pct': _median_steps(seeds.values(), target)})
        ax.axhline(BEHAVIOR_RETURN[task], color='k', ls='--', lw=1, label='behavior data')
        ax.set_xlabel('environment steps')
        ax.set_ylabel('eval return (dense env, deterministic)')
        ax.set_title(f'{folder}: mean over seeds, min-max band')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc='upper center', bbox_to_anchor=(0.5, -0.15), ncol=3)
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, f'figure1_{folder}.png'), dpi=110)
        plt.close(fig)
        keys = sorted({k for r in curves_rows.values() for k in r})
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(['env_steps'] + keys)
        for s in sorted(curves_rows):
            w.writerow([s] + [f'{curves_rows[s].get(k, math.nan):.2f}' for k in keys])
        write_text(os.path.join(out_dir, f'figure1_{folder}_curves.csv'), buf.getvalue())
    if not table:
        print('no runs found under', runs_dir, file=sys.stderr)
        return 1
    buf = io.StringIO()
    w = csv.DictWriter(buf, list(table[0]))
    w.writeheader()
    w.writerows(table)
    name = folder_of('figure1', variant)
    write_text(os.path.join(out_dir, f'{name}.csv'), buf.getvalue())
    lines = ['| task | method | seeds | steps (equal / own max) | return at equal steps | '
             'IQM [95% interval] at equal steps | '
             '% dense expert | % behavior data | mean of last 5 evals | best | seeds reaching '
             '80% of the expert | median steps to 80% |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in table:
        steps = r['median_steps_to_80pct']
        iqm = f"{r['iqm_at_equal_steps']:.0f}" + (
            f" [{r['ci_low']:.0f}, {r['ci_high']:.0f}]" if math.isfinite(r['ci_low']) else '')
        lines.append(
            f"| {r['task']} | {r['method']} | {r['seeds']} | {r['equal_steps']:,} / "
            f"{r['max_steps']:,} | {r['return_at_equal_steps']:.0f} ± {r['std']:.0f} | {iqm} | "
            f"{_pct(r['pct_expert'])} | {_pct(r['pct_behavior'])} | {r['last5_mean']:.0f} | "
            f"{r['best_mean']:.0f} | {_count(r['seeds_reaching_80pct'])} | "
            f"{f'{steps:,.0f}' if math.isfinite(steps) else '-'} |")
    text = '\n'.join(lines) + '\n'
    print(text)
    write_text(os.path.join(out_dir, f'{name}_table.md'), text)
    return 0


def run_on_ray(args: argparse.Namespace) -> int:
    """``run --executor ray``: each seed one Ray task of 1 CPU, resuming its run directory."""
    from logo_agent.experiments.ray_engine import RayExecutor  # Ray: an optional extra

    with RayExecutor(args.address) as pool:
        futures = [pool.submit(run, args.task, args.method, seed, args.runs_dir,
                               args.iterations, args.demos_dir, args.variant, args.settings,
                               args.archive)
                   for seed in args.seeds]
        for future in futures:
            print(future.result(), flush=True)
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument('--runs-dir', '--storage', dest='runs_dir', default='/tmp/figure1',
                        help='run directories (with --executor ray on several machines: a '
                        'path every node sees)')
    common.add_argument('--out', default=os.path.join(ROOT, 'benchmarks', 'results'))
    sub = parser.add_subparsers(dest='cmd', required=True)
    p_run = sub.add_parser('run', help='train (or continue) runs', parents=[common])
    p_run.add_argument('task', choices=TASKS)
    p_run.add_argument('method', choices=list(METHODS))
    p_run.add_argument('seeds', type=int, nargs='+')
    p_run.add_argument('--iterations', type=int, default=0,
                       help="budget in iterations (default: the config's)")
    p_run.add_argument('--demos-dir', default='',
                       help='folder of Hopper.npz, HalfCheetah.npz, Walker2d.npz')
    p_run.add_argument('--set', dest='settings', action='append', default=[],
                       metavar='KEY=VALUE', help='config override of a --variant (repeatable)')
    p_run.add_argument('--archive', default=ARCHIVE,
                       help='where each run keeps its evaluation curve (default: '
                       'benchmarks/results/figure1_runs)')
    p_run.add_argument('--executor', choices=('local', 'ray'), default='local',
                       help='local: the seeds one after another here (default); ray: one Ray '
                       'task of 1 CPU per seed, all at once')
    p_run.add_argument('--address', help='with --executor ray: the cluster to join (HOST:PORT '
                       'or auto; default: start one on this machine)')
    p_sum = sub.add_parser('summary', help='figures and the table from the runs on disk',
                           parents=[common])
    for p in (p_run, p_sum):
        p.add_argument('--variant', default='',
                       help='runs kept apart in <task>_<variant> folders (e.g. other settings)')
    args = parser.parse_args()
    if args.cmd == 'run' and args.settings and not args.variant:
        parser.error('--set needs --variant NAME: runs with other settings are kept apart '
                     'from the main table')
    if args.cmd == 'run' and args.executor == 'ray':
        return run_on_ray(args)
    if args.cmd == 'run':
        for seed in args.seeds:
            print(run(args.task, args.method, seed, args.runs_dir, args.iterations,
                      args.demos_dir, args.variant, args.settings, args.archive), flush=True)
        return 0
    os.makedirs(args.out, exist_ok=True)
    return summary(args.runs_dir, args.out, variant=args.variant)


if __name__ == '__main__':
    sys.exit(main())
