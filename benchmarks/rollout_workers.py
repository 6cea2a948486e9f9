"""Rollout steps/s: envs in the trainer's process vs in worker processes (``env.workers``).

For each env and ``num_envs`` in 1, 2, 4, 8: the trainer's collector (``VectorRollout``) with a
freshly initialised 128x128 policy (float64 for MuJoCo, float32 for the robot envs, as the
experiment configs), ``--steps`` environment steps per measurement (split over the envs),
best of ``--repeats`` (the machine is shared: the best run is the least disturbed one).
``workers`` 0 = every env in the trainer's process; W = the envs in W + 1 shares, one
stepped in the trainer's process and one in each of W worker processes. Worker start-up time
is reported apart (it is paid once per run). Writes benchmarks/results/rollout_workers.json
and prints a markdown table.

    python benchmarks/rollout_workers.py [--quick]
"""
import argparse
import json
import os
import platform
import time

from logo_agent.core.fileio import write_text
from logo_agent.core.policies import limit_torch_threads, Policy, RunningMeanStd
from logo_agent.training.rollout import VectorRollout
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
ENVS = [
    ('DelayedInvertedDoublePendulum-v5', {}, torch.float64),
    ('SparseHopper-v5', {}, torch.float64),
    ('logo_agent/KinematicWaypoint-v0', {}, torch.float32),
    ('logo_agent/BulletWaypoint-v0', {}, torch.float32),
]


def measure(env_id, kwargs, dtype, num_envs, workers, steps, repeats):
    t0 = time.perf_counter()
    rollout = VectorRollout(env_id, kwargs, num_envs, seed=0, workers=workers)
    startup = time.perf_counter() - t0
    try:
        obs_dim = rollout.obs.shape[1]
        n_out = int(rollout.space.n) if rollout.discrete else int(rollout.space.shape[0])
        torch.manual_seed(0)
        policy = Policy(obs_dim, n_out, rollout.discrete).to(dtype)
        rms = RunningMeanStd(obs_dim)
        gen = torch.Generator().manual_seed(0)
        per_env = max(1, steps // num_envs)
        rollout.collect(policy, rms, max(1, 200 // num_envs), gen)  # warm-up
        best = float('inf')
        for _ in range(repeats):
            t = time.perf_counter()
            rollout.collect(policy, rms, per_env, gen)
            best = min(best, time.perf_counter() - t)
        return per_env * num_envs / best, startup
    finally:
        rollout.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=4000)
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--quick', action='store_true', help='1000 steps, 1 repeat')
    parser.add_argument('--out', default=os.path.join(HERE, 'results',
                                                      'rollout_workers.json'))
    args = parser.parse_args()
    if args.quick:
        args.steps, args.repeats = 1000, 1
    limit_torch_threads()
    rows = []
    for env_id, kwargs, dtype in ENVS:
        for num_envs in (1, 2, 4, 8):
            for workers in (0, 1, 2):
                if workers > num_envs:
                    continue
                rate, startup = measure(env_id, kwargs, dtype, num_envs, workers, args.steps,
                                        args.repeats)
                rows.append({'env_id': env_id, 'num_envs': num_envs, 'workers': workers,
                             'steps_per_s': round(rate, 1), 'startup_s': round(startup, 2)})
                print(json.dumps(rows[-1]), flush=True)
    result = {'machine': f'{platform.node()} {os.cpu_count()} cores',
              'load_average': os.getloadavg(), 'steps': args.steps,
              'repeats': args.repeats, 'rows': rows}
    write_text(args.out, json.dumps(result, indent=1) + '\n')
    print('| env | num_envs | in-process | 1 worker | 2 workers |')
    print('|---|---|---|---|---|')
    for env_id, _, _ in ENVS:
        for num_envs in (1, 2, 4, 8):
            cells = {r['workers']: f"{r['steps_per_s']:.0f}" for r in rows
                     if r['env_id'] == env_id and r['num_envs'] == num_envs}
            print(f"| {env_id} | {num_envs} | {cells.get(0, '-')} | {cells.get(1, '-')} | "
                  f"{cells.get(2, '-')} |")


if __name__ == '__main__':
    main()
