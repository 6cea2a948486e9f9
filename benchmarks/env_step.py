#!/usr/bin/env python3
"""Cost of one training env step of the robot tasks, this checkout against another.

Each measurement is a fresh process that builds the training rollout's envs
(``InProcessEnvs``: four ``logo_agent/Bullet*-v0`` envs, sparse reward, in one process, as
the robot configs have them), steps them 50 times to warm up, then times 512 vector steps
(2048 env steps) with seeded random actions. With ``--against DIR`` (another checkout of
this repository, e.g. ``git worktree add /tmp/before COMMIT``) the two checkouts are
measured in turn, interleaved, ``--repeats`` times, so machine drift hits both alike; the
ratio after / before of the fastest repeats is what to read (another job on the machine only
ever adds time; the medians are reported too).

Usage (after ``source scripts/env.sh``)::

    OMP_NUM_THREADS=1 python benchmarks/env_step.py [--against DIR] [--repeats 3]

Writes benchmarks/results/env_step.json (``--out`` elsewhere) and prints a table.
"""
import argparse
import os
from pathlib import Path
import platform
import statistics
import subprocess
import sys
from typing import Dict, List, Optional

from logo_agent.core.fileio import write_json

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('turtlebot_sim', 'logo_agent', 'demo_recorder')
ENV_IDS = ('logo_agent/BulletObstacle-v0', 'logo_agent/BulletWaypoint-v0')

_MEASURE = '''
import sys, time
import numpy as np
from logo_agent.envs.vector import InProcessEnvs
envs = InProcessEnvs(sys.argv[1], {'reward': 'sparse'}, 4)
envs.reset([0, 1, 2, 3])
actions = np.random.default_rng(0).integers(15, size=(562, 4))
for a in actions[:50]:
    envs.step(a)
t0 = time.perf_counter()
for a in actions[50:]:
    envs.step(a)
print((time.perf_counter() - t0) / (512 * 4) * 1e6)
envs.close()
'''


def measure(checkout: Path, env_id: str) -> float:
    """Microseconds per env step with ``checkout``'s packages first on the path."""
    env = dict(os.environ, OMP_NUM_THREADS='1')
    paths = [str(checkout / 'src' / p) for p in PACKAGES]
    env['PYTHONPATH'] = os.pathsep.join(paths + [env.get('PYTHONPATH', '')])
    out = subprocess.run([sys.executable, '-c', _MEASURE, env_id], capture_output=True,
                         text=True, env=env, timeout=300, cwd=str(checkout))
    if out.returncode != 0:
        lines = out.stderr.strip().splitlines() or ['no output']
        raise SystemExit(f'env_step: measuring {env_id} in {checkout} failed: {lines[-1]}')
    return float(out.stdout.strip().splitlines()[-1])


def commit_of(checkout: Path) -> str:
    out = subprocess.run(['git', '-C', str(checkout), 'rev-parse', '--short', 'HEAD'],
                         capture_output=True, text=True)
    return out.stdout.strip() or 'unknown'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--against', type=Path, default=None,
                        help='another checkout to measure interleaved with this one')
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--out', type=Path, default=ROOT / 'benchmarks' / 'results'
                        / 'env_step.json')
    args = parser.parse_args()
    if args.against is not None and not (args.against / 'src' / 'logo_agent').is_dir():
        raise SystemExit(f'env_step: --against {args.against} is not a checkout of this '
                         'repository (no src/logo_agent)')
    checkouts = {'this': ROOT}
    if args.against is not None:
        checkouts = {'before': args.against.resolve(), 'this': ROOT}
    times: Dict[str, Dict[str, List[float]]] = {
        name: {e: [] for e in ENV_IDS} for name in checkouts}
    for _ in range(args.repeats):
        for env_id in ENV_IDS:
            for name, path in checkouts.items():
                times[name][env_id].append(measure(path, env_id))
    rows = []
    for env_id in ENV_IDS:
        row = {'env': env_id}
        for name in checkouts:
            row[f'{name}_us'] = [round(t, 1) for t in times[name][env_id]]
            row[f'{name}_min_us'] = round(min(times[name][env_id]), 1)
            row[f'{name}_median_us'] = round(statistics.median(times[name][env_id]), 1)
        if 'before' in checkouts:
            row['ratio_min'] = round(row['this_min_us'] / row['before_min_us'], 3)
            row['ratio_median'] = round(row['this_median_us'] / row['before_median_us'], 3)
        rows.append(row)
    result = {'commits': {name: commit_of(path) for name, path in checkouts.items()},
              'repeats': args.repeats, 'envs_per_process': 4, 'timed_env_steps': 2048,
              'machine': {'cpus': os.cpu_count(), 'processor': platform.processor(),
                          'load_average': os.getloadavg()},
              'rows': rows}
    write_json(args.out, result)
    header: Optional[str] = None
    for row in rows:
        cells = [row['env']] + [f"{row[f'{n}_min_us']:.0f} / {row[f'{n}_median_us']:.0f} us"
                                for n in checkouts]
        if 'ratio_min' in row:
            cells.append(f"{row['ratio_min']:.2f}x / {row['ratio_median']:.2f}x")
        if header is None:
            header = ' | '.join(['env'] + [f'{n} (min / median)' for n in checkouts]
                                + (['this / before (min / median)']
                                   if 'before' in checkouts else []))
            print(header)
        print(' | '.join(cells))
    return 0


if __name__ == '__main__':
    sys.exit(main())
