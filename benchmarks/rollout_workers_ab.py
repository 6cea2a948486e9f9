#!/usr/bin/env python3
"""One experiment config's batch collected with ``env.workers`` 0 and 1, interleaved.

Both collectors exist at once (the trainer's process alone, and the trainer's process plus
one worker process, each stepping half of ``env.num_envs``) and collect ``train.batch_size``
steps in turn, ``--repeats`` times, with the same freshly initialised 128x128 policy; the
medians and their ratio are printed. Interleaving puts both under the same machine state,
which ``rollout_workers.py`` (one variant after the other) does not.

    OMP_NUM_THREADS=1 python benchmarks/rollout_workers_ab.py config/experiments/logo_waypoint.yaml
"""
import argparse
import os
from pathlib import Path
import platform
import statistics
import time

os.environ.setdefault('OMP_NUM_THREADS', '1')

from logo_agent.core.config import load_config  # noqa: E402
from logo_agent.core.fileio import read_json, write_json  # noqa: E402
from logo_agent.core.policies import Policy, RunningMeanStd  # noqa: E402
from logo_agent.envs.vector import worker_context  # noqa: E402
from logo_agent.training.evaluation import PRELOAD  # noqa: E402
from logo_agent.training.rollout import VectorRollout  # noqa: E402
import torch  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('config')
    parser.add_argument('--repeats', type=int, default=6)
    parser.add_argument('--out', default=str(Path(__file__).resolve().parent / 'results' /
                                             'rollout_workers_ab.json'),
                        help='JSON the result is merged into (one entry per config name)')
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg = load_config(args.config)
    n, batch = cfg.env.num_envs, cfg.train.batch_size
    context = worker_context(PRELOAD)
    rollouts = {w: VectorRollout(cfg.env.id, cfg.env.kwargs, n, 0, workers=w, context=context)
                for w in (0, 1)}
    try:
        first = rollouts[0]
        obs_dim, space = first.obs.shape[1], first.space
        out = int(space.n) if first.discrete else int(space.shape[0])
        torch.manual_seed(0)
        policy = Policy(obs_dim, out, first.discrete, cfg.algorithm.hidden,
                        cfg.algorithm.activation).to(cfg.algorithm.torch_dtype)
        rms = RunningMeanStd(obs_dim)
        gen = torch.Generator().manual_seed(0)
        for rollout in rollouts.values():  # warm-up
            rollout.collect(policy, rms, 20, gen)
        times = {w: [] for w in rollouts}
        for _ in range(args.repeats):
            for w, rollout in rollouts.items():
                t0 = time.perf_counter()
                rollout.collect(policy, rms, batch // n, gen)
                times[w].append(time.perf_counter() - t0)
    finally:
        for rollout in rollouts.values():
            rollout.close()
    for w, t in times.items():
        print(f'{cfg.name}: {n} envs, workers {w}: median {statistics.median(t):.3f} s per '
              f'batch of {batch} ({", ".join(f"{x:.2f}" for x in t)})')
    ratio = statistics.median(times[1]) / statistics.median(times[0])
    print(f'{cfg.name}: workers 1 / workers 0 = {ratio:.2f}')
    out = Path(args.out)
    results = read_json(out) or {}
    results[cfg.name] = {'config': args.config, 'num_envs': n, 'batch': batch,
                         'seconds': {str(w): t for w, t in times.items()},
                         'workers1_over_workers0': ratio, 'load_avg': list(os.getloadavg()),
                         'machine': platform.machine(), 'cpu_count': os.cpu_count()}
    write_json(out, results, indent=2)


if __name__ == '__main__':
    main()
