#!/usr/bin/env python3
"""Throughput of training, per task: env stepping, rollouts, one update, a whole iteration.

Tasks (each its experiment config): ``delayed_idp`` (DelayedInvertedDoublePendulum-v5,
config/experiments/mujoco_idp_logo.yaml), ``sparse_hopper`` (SparseHopper-v5,
mujoco_hopper_logo.yaml) and ``waypoint`` (the in-process PyBullet TurtleBot3,
logo_waypoint.yaml). For each, in one run:

- ``env_1core``: raw env steps/s with random actions, one process (resets included);
- ``env_2cores``: the same in two processes at once (multiprocessing, spawn), summed;
- ``rollout_n1`` / ``rollout_nN``: steps/s of ``VectorRollout.collect`` with the policy
  sampling actions, with 1 env and with the config's ``env.num_envs`` (and its
  ``env.workers`` where the config has that key);
- ``update``: one ``Learner.update`` (the config's algorithm, LOGO here) on one collected batch
  of the config's ``train.batch_size``, with the config's settings and with the fast ones
  (float32 with the step direction F^-1 g solved in float64, the Fisher matrix on every k-th
  time step, about 2500 samples: where they differ from the config's), against
  sb3-contrib ``TRPO.train()`` (float32, the same 128x128 tanh policy and value networks, its
  default CG / critic settings) on its own buffer of the same size from an env with the same
  spaces (the dense MuJoCo env; the same robot env); repeats interleaved, medians compared;
- ``iteration``: ``Trainer.iterate`` (collect, update, metrics row, latest checkpoint; no
  evaluation) at the config's batch size, steps/s, with the config's settings and the fast
  ones; where the config keeps its envs in the trainer's process, each also with
  ``env.workers=1`` (the envs in two shares, the trainer's process and one worker: stepping
  on two cores, the same batches) and with ``env.workers=1`` and ``env.collect_in_workers``
  (each share collects its whole part of the batch with its own copy of the policy: one
  exchange per batch; other action draws, the same statistics);
- ratios: ``update / sb3`` (target <= 0.6) and ``iteration time / (batch x one random step)``,
  the whole iteration against what one core needs just to step the env for that batch with
  random actions (target <= 1.5). The random stepping of the ratio is timed in the trainer's
  process right after each timed iteration (``STEPPING_SAMPLE`` steps of a raw env of its
  own, the median over the iterations), so the two sides of the ratio see the same machine:
  a VM's speed drifts by a quarter within minutes, and one stepping measurement at the start
  moved the ratio by as much.

Threads: ``OMP_NUM_THREADS=1`` and ``torch.set_num_threads(1)`` are set here, before torch is
imported, for this process and the stepping workers. Ratios come from one run; absolute
numbers depend on what else the machine runs (the load average is recorded).

Usage (after ``source scripts/env.sh``)::

    nice -n 5 python benchmarks/throughput.py [--quick] [--tasks delayed_idp waypoint]
        [--hopper-demos PATH]

``--quick``: batch 1000, short stepping, one repeat (a check that everything runs; its ratios
are not the targets' numbers). Writes benchmarks/results/throughput.json and throughput.md
(``--out-dir`` elsewhere) and prints a table.
"""
import argparse
import copy
import math
import multiprocessing
import os
from pathlib import Path
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any, Dict, List, Tuple

os.environ['OMP_NUM_THREADS'] = '1'  # before torch / numpy start their thread pools
os.environ['MKL_NUM_THREADS'] = '1'

from logo_agent.core.config import ConfigError, load_config  # noqa: E402
from logo_agent.core.fileio import read_json, write_json, write_text  # noqa: E402
from logo_agent.core.policies import Policy, RunningMeanStd  # noqa: E402
from logo_agent.training.rollout import make_env, VectorRollout  # noqa: E402
from logo_agent.training.trainer import Trainer  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from update_speed import sb3_train_timer  # noqa: E402 - the sibling benchmark's timer

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / 'benchmarks' / 'results'
TASKS = {
    'delayed_idp': ROOT / 'config' / 'experiments' / 'mujoco_idp_logo.yaml',
    'sparse_hopper': ROOT / 'config' / 'experiments' / 'mujoco_hopper_logo.yaml',
    'waypoint': ROOT / 'config' / 'experiments' / 'logo_waypoint.yaml',
}
TARGET_UPDATE_RATIO = 0.6
TARGET_ITERATION_RATIO = 1.5
#: Samples the fast variant keeps in the Fisher matrix: measured, the natural-gradient step
#: is then within cosine 0.985 (IDP) and 0.998 (Hopper) of the whole batch's
#: (benchmarks/results/update_value_iters.md).
FAST_FISHER_SAMPLES = 2500
#: Random steps timed after each timed iteration (the ratio's 1-core stepping; capped below
#: the batch, so Hopper's 20000-step batch costs a quarter of it in stepping).
STEPPING_SAMPLE = 5000


class Stepper:
    """One raw env in this process, stepped with random actions on demand (resets included)."""

    def __init__(self, env_id: str, kwargs: Dict[str, Any], seed: int = 0) -> None:
        self.env = make_env(env_id, kwargs)
        self.env.reset(seed=seed)
        self.env.action_space.seed(seed)

    def seconds_per_step(self, steps: int) -> float:
        env = self.env
        t0 = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()
        return (time.perf_counter() - t0) / steps

    def close(self) -> None:
        self.env.close()


def random_steps(env_id: str, kwargs: Dict[str, Any], steps: int, seed: int
                 ) -> Tuple[int, float]:
    """Step one env ``steps`` times with random actions (resetting at episode ends).

    Returns (steps, seconds); env creation and the first reset are not timed.
    """
    torch.set_num_threads(1)
    stepper = Stepper(env_id, kwargs, seed)
    try:
        return steps, stepper.seconds_per_step(steps) * steps
    finally:
        stepper.close()


def _random_steps_job(args: Tuple[str, Dict[str, Any], int, int]) -> Tuple[int, float]:
    return random_steps(*args)


def env_rates(env_id: str, kwargs: Dict[str, Any], steps: int) -> Dict[str, float]:
    """Random-action steps/s on one core, and summed over two processes stepping at once."""
    n, t = random_steps(env_id, kwargs, steps, seed=0)
    ctx = multiprocessing.get_context('spawn')
    with ctx.Pool(2) as pool:
        pool.map(_random_steps_job, [(env_id, kwargs, 10, 9), (env_id, kwargs, 10, 9)])  # start
        t0 = time.perf_counter()
        done = pool.map(_random_steps_job, [(env_id, kwargs, steps, 1),
                                            (env_id, kwargs, steps, 2)])
        wall = time.perf_counter() - t0
    return {'env_1core': n / t, 'env_2cores': sum(s for s, _ in done) / wall}


def rollout_rate(cfg, num_envs: int, total_steps: int, dtype: torch.dtype) -> float:
    """Steps/s of ``VectorRollout.collect`` with a fresh policy sampling the actions."""
    # env.workers (rollouts in worker processes) once the config has it, as the trainer does.
    workers = min(int(getattr(cfg.env, 'workers', 0)), num_envs)
    extra = {'workers': workers} if workers else {}
    rollout = VectorRollout(cfg.env.id, cfg.env.kwargs, num_envs, seed=0, **extra)
    try:
        obs_dim = int(np.prod(rollout.obs.shape[1:]))
        space = rollout.space
        act_dim = int(space.n) if rollout.discrete else int(space.shape[0])
        torch.manual_seed(0)
        policy = Policy(obs_dim, act_dim, rollout.discrete, cfg.algorithm.hidden,
                        cfg.algorithm.activation).to(dtype)
        rms = RunningMeanStd(obs_dim)
        gen = torch.Generator().manual_seed(0)
        steps_per_env = max(1, total_steps // num_envs)
        rollout.collect(policy, rms, min(steps_per_env, 20), gen)  # warm-up
        t0 = time.perf_counter()
        batch, _, _ = rollout.collect(policy, rms, steps_per_env, gen)
        return batch.size / (time.perf_counter() - t0)
    finally:
        rollout.close()


def make_sb3(cfg, batch: int):
    """Return a function timing sb3-contrib ``TRPO.train()`` on one buffer (seconds), and env."""
    env_id = cfg.env.eval_id or cfg.env.id
    kwargs = cfg.env.eval_kwargs if cfg.env.eval_id else cfg.env.kwargs
    env = make_env(env_id, kwargs)
    return sb3_train_timer(env, batch, cfg.algorithm.hidden), env


def make_update(trainer: Trainer):
    """Return a function timing one ``Learner.update`` on one collected batch (seconds)."""
    batch, _, _ = trainer.rollout.collect(trainer.learner.policy, trainer.obs_rms,
                                          trainer.steps_per_env, trainer.generator)
    delta_k = trainer.cfg.guidance.delta_0 if trainer.cfg.algorithm.name == 'logo' else None
    learner = trainer.learner

    def run() -> float:
        trial = copy.deepcopy(learner)  # every repeat starts from the same state (untimed)
        t0 = time.perf_counter()
        trial.update(batch, delta_k=delta_k)
        return time.perf_counter() - t0
    return run, batch.size


def load_task(path: Path, overrides: List[str]):
    # The value fits beside the trust-region steps (the default; --set
    # algorithm.overlap_value_fits=false to compare).
    base = ['train.iterations=100000', 'train.eval_every=100000', 'train.progress=false',
            'train.plot=false', 'train.tensorboard=false', 'algorithm.overlap_value_fits=true']
    return load_config(str(path), base + overrides)


def bench_task(name: str, path: Path, args: argparse.Namespace, workdir: str
               ) -> Dict[str, Any]:
    overrides = list(args.set)
    if args.quick:
        overrides.append('train.batch_size=1000')
    if name == 'sparse_hopper' and args.hopper_demos:
        overrides.append(f'guidance.path={args.hopper_demos}')
    cfg = load_task(path, overrides)
    batch = cfg.train.batch_size
    out: Dict[str, Any] = {'config': str(path.relative_to(ROOT)), 'env_id': cfg.env.id,
                           'batch': batch, 'num_envs': cfg.env.num_envs,
                           'dtype': cfg.algorithm.dtype,
                           'fisher_stride': cfg.algorithm.fisher_stride,
                           'env_workers': int(getattr(cfg.env, 'workers', 0))}
    steps = args.env_steps
    out.update(env_rates(cfg.env.id, cfg.env.kwargs, steps))
    out['rollout_n1'] = rollout_rate(cfg, 1, min(batch, steps), cfg.algorithm.torch_dtype)
    out['rollout_nN'] = rollout_rate(cfg, cfg.env.num_envs, min(batch, steps),
                                     cfg.algorithm.torch_dtype)
    # One update vs sb3-contrib, interleaved: with the config's settings and, where they
    # differ, the fast ones (float32 with F^-1 g in float64, the Fisher on every k-th step).
    stride = fast_fisher_stride(batch)
    out['fast_fisher_stride'] = stride
    variants = {'config': []}
    if cfg.algorithm.dtype != 'float32' or cfg.algorithm.fisher_stride != stride:
        variants['fast'] = ['algorithm.dtype=float32', 'algorithm.direction_dtype=float64',
                            f'algorithm.fisher_stride={stride}']
    trainers = {v: Trainer(load_task(path, overrides + extra),
                           os.path.join(workdir, f'{name}-{v}'))
                for v, extra in variants.items()}
    fns: Dict[str, Any] = {}
    envs = []
    try:
        for v, trainer in trainers.items():
            fns[f'update_{v}'], _ = make_update(trainer)
        fns['sb3'], env = make_sb3(cfg, batch)
        envs.append(env)
        stepper = Stepper(cfg.env.id, cfg.env.kwargs)
        envs.append(stepper)
        for fn in fns.values():  # warm-up
            fn()
        times: Dict[str, List[float]] = {k: [] for k in fns}
        for _ in range(args.repeats):
            for key, fn in fns.items():
                times[key].append(fn())
        for key, t in times.items():
            out[f'{key}_median_s'] = statistics.median(t)
            out[f'{key}_min_s'] = min(t)
            out[f'{key}_all_s'] = t
        for v in variants:
            out[f'update_{v}_over_sb3'] = out[f'update_{v}_median_s'] / out['sb3_median_s']
        # Whole iterations, after one warm-up iteration each: the config's settings and the
        # fast ones, each also with the envs in two shares where the config keeps them all
        # in the trainer's process (env.workers=1: stepping on both cores, the same batches).
        for trainer in trainers.values():
            trainer.close()
        trainers = {}
        split = not out['env_workers'] and cfg.env.num_envs > 1
        # Where the envs step: all in the trainer's process; in two shares stepped at once
        # (actions sent each step); two shares each collected whole, the second by a worker
        # with its own copy of the policy (env.collect_in_workers).
        placements = [('', [])] + ([('w1_', ['env.workers=1']),
                                    ('c1_', ['env.workers=1', 'env.collect_in_workers=true'])]
                                   if split else [])
        for v, extra in variants.items():
            for place, where in placements:
                tag = ('' if v == 'config' else 'fast_') + place
                more = extra + where
                out.update(time_iterations(path, overrides + more, batch, args.iterations,
                                           os.path.join(workdir, f'{name}-{tag or "config"}'),
                                           f'iteration_{tag}', stepper,
                                           min(batch, STEPPING_SAMPLE)))
                out[f'iteration_{tag}over_env_1core'] = out[f'iteration_{tag}median_s'] / (
                    batch * out[f'iteration_{tag}step_s'])
                # The same iteration against the stepping timed once, at the task's start.
                out[f'iteration_{tag}over_env_1core_at_start'] = (
                    out[f'iteration_{tag}median_s'] / (batch / out['env_1core']))
    finally:
        for trainer in trainers.values():
            trainer.close()
        for env in envs:
            env.close()
    return out


def time_iterations(path: Path, overrides: List[str], batch: int, iterations: int,
                    run_dir: str, prefix: str, stepper: Stepper, stepping: int
                    ) -> Dict[str, Any]:
    """Time ``Trainer.iterate`` (after one warm-up iteration); keys start with ``prefix``.

    After each timed iteration ``stepper`` takes ``stepping`` random steps: ``step_s`` is
    the median seconds per step, the 1-core stepping the iteration is compared with.
    """
    trainer = Trainer(load_task(path, overrides), run_dir)
    try:
        trainer.iterate()
        times, steps = [], []
        for _ in range(iterations):
            t0 = time.perf_counter()
            row = trainer.iterate()
            times.append(time.perf_counter() - t0)
            steps.append(stepper.seconds_per_step(stepping))
    finally:
        trainer.close()
    return {f'{prefix}median_s': statistics.median(times), f'{prefix}all_s': times,
            f'{prefix}rollout_s': float(row['rollout_time']),
            f'{prefix}update_s': float(row['update_time']),
            f'{prefix}steps_per_s': batch / statistics.median(times),
            f'{prefix}step_s': statistics.median(steps), f'{prefix}step_all_s': steps}


def fast_fisher_stride(batch: int) -> int:
    """Return the Fisher stride that keeps about 2500 samples or more in F (IDP 2, Hopper 8)."""
    return max(1, batch // FAST_FISHER_SAMPLES)


def machine() -> Dict[str, Any]:
    uptime = subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()
    return {'machine': platform.machine(), 'processor': platform.processor(),
            'cpu_count': os.cpu_count(), 'torch': torch.__version__,
            'torch_threads': torch.get_num_threads(),
            'omp_num_threads': os.environ['OMP_NUM_THREADS'], 'uptime': uptime,
            'load_avg': list(os.getloadavg())}


def _fast(r: Dict[str, Any]) -> str:
    """Return the key prefix of the fast update: the config's own where it is already fast."""
    return 'update_fast' if 'update_fast_median_s' in r else 'update_config'


def table(results: Dict[str, Any]) -> str:
    """Markdown table of the results (one row per task)."""
    lines = ['| task | env 1 core | env 2 cores | rollout n=1 | rollout n=N (N) | update, '
             'config s | update, fast s | sb3 train() s | update / sb3: config, fast | '
             'iteration steps/s (config) | iteration / 1-core stepping: config, fast | '
             'the same, fast, shares collected whole in two processes |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for name, r in results['tasks'].items():
        if 'error' in r:
            lines.append(f"| {name} | {r['error']} |" + ' |' * 10)
            continue
        fast = _fast(r)
        it_fast = r.get('iteration_fast_over_env_1core', r['iteration_over_env_1core'])
        shares = r.get('iteration_fast_c1_over_env_1core',
                       r.get('iteration_c1_over_env_1core', math.nan))
        lines.append(
            f"| {name} | {r['env_1core']:.0f} | {r['env_2cores']:.0f} | {r['rollout_n1']:.0f} "
            f"| {r['rollout_nN']:.0f} ({r['num_envs']}) | {r['update_config_median_s']:.3f} "
            f"| {r[f'{fast}_median_s']:.3f} | {r['sb3_median_s']:.3f} | "
            f"{r['update_config_over_sb3']:.2f}, {r[f'{fast}_over_sb3']:.2f} "
            f"| {r['iteration_steps_per_s']:.0f} | {r['iteration_over_env_1core']:.2f}, "
            f'{it_fast:.2f} | {shares:.2f} |')
    return '\n'.join(lines)


def settings(results: Dict[str, Any]) -> str:
    """One line per task: what "config" and "fast" mean there."""
    lines = []
    for name, r in results['tasks'].items():
        if 'error' in r:
            continue
        fast = (f"float32, `direction_dtype` float64, `fisher_stride` {r['fast_fisher_stride']}"
                if 'update_fast_median_s' in r else 'the same (the config is already fast)')
        lines.append(f"- {name}: config = {r['dtype']}, `fisher_stride` "
                     f"{r.get('fisher_stride', 1)}; fast = {fast}.")
    return '\n'.join(lines)


def breakdown(results: Dict[str, Any]) -> str:
    """Markdown table: one iteration's seconds, its rollout and update parts (last timed)."""
    lines = ['| task | settings | envs | batch | iteration s | rollout s | update s | '
             'batch x 1-core random step s (timed beside) | iteration / 1-core stepping | '
             'the same, against the stepping timed at the start |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for name, r in results['tasks'].items():
        if 'error' in r:
            continue
        for tag, what in (('', 'config'), ('w1_', 'config'), ('c1_', 'config'),
                          ('fast_', 'fast'), ('fast_w1_', 'fast'), ('fast_c1_', 'fast')):
            key = f'iteration_{tag}'
            if f'{key}median_s' not in r:
                continue
            if 'c1' in tag:
                where = (f"{r['num_envs']}, `env.workers=1`, `env.collect_in_workers` (two "
                         'shares collected whole, one by a worker)')
            elif 'w1' in tag:
                where = f"{r['num_envs']}, `env.workers=1` (trainer's process + 1 worker)"
            elif r['env_workers']:
                where = f"{r['num_envs']}, {r['env_workers']} worker(s)"
            else:
                where = f"{r['num_envs']} in the trainer's process"
            lines.append(f"| {name} | {what} | {where} | {r['batch']} | "
                         f"{r[f'{key}median_s']:.2f} | {r[f'{key}rollout_s']:.2f} | "
                         f"{r[f'{key}update_s']:.2f} | {r['batch'] * r[f'{key}step_s']:.2f} | "
                         f"{r[f'{key}over_env_1core']:.2f} | "
                         f"{r[f'{key}over_env_1core_at_start']:.2f} |")
    return '\n'.join(lines)


def closing(results: Dict[str, Any]) -> str:
    """Markdown table: what the iteration ratio target needs, from this run's own numbers.

    ``target`` = 1.5 x the batch's 1-core random stepping. Two bounds on one iteration: the
    batch stepped on every core with no policy at all, followed by the fast update (rollout
    and update in turn, as Algorithm 1 orders them), and the whole work (1-core stepping plus
    the fast update) spread perfectly over the cores, i.e. the update overlapping the
    stepping. Neither counts the policy's forward passes, the copies or the bookkeeping.
    The 1-core stepping is the one timed beside the config's iterations; the 2-core rate,
    timed at the start, is scaled by how much the 1-core stepping slowed or sped up since.
    """
    cores = int(results['machine']['cpu_count'] or 1)
    lines = ['| task | target s | now s, config (rollout + update) | stepping on every core s '
             '| update, fast s | in turn: stepping on every core + fast update s (ratio) '
             '| overlapped: (1-core stepping + fast update) / cores s (ratio) |',
             '|---|---|---|---|---|---|---|']
    for name, r in results['tasks'].items():
        if 'error' in r:
            continue
        one = r['batch'] * r['iteration_step_s']
        target = TARGET_ITERATION_RATIO * one
        drift = r['iteration_step_s'] * r['env_1core']
        every = r['batch'] / r['env_2cores'] * drift
        fast = r[f'{_fast(r)}_median_s']
        in_turn = every + fast
        overlapped = (one + fast) / cores
        lines.append(
            f"| {name} | {target:.2f} | {r['iteration_median_s']:.2f} "
            f"({r['iteration_rollout_s']:.2f} + {r['iteration_update_s']:.2f}) | {every:.2f} "
            f'| {fast:.2f} | {in_turn:.2f} ({in_turn / one:.2f}) | {overlapped:.2f} '
            f'({overlapped / one:.2f}) |')
    return '\n'.join(lines)


def load_note(results: Dict[str, Any]) -> str:
    """Describe the machine's load from the 1-minute load average at the start and end."""
    start = results.get('load_start')
    end = results['machine']['load_avg'][0]
    if start is None:
        return 'The load was not recorded at the start.'
    # The benchmark itself keeps one core busy, so only the start tells of other jobs (a
    # 1-minute average still carries up to a minute of whatever ran before).
    word = 'nearly idle' if start < 0.6 else 'busy with other jobs, or just after them'
    return (f'1-minute load average {start:.2f} at the start ({word}) and {end:.2f} at the '
            'end (this benchmark adds about 1).')


def report(results: Dict[str, Any]) -> str:
    m = results['machine']
    mode = 'quick' if results['quick'] else 'full'
    return f'''# Training throughput ({mode} mode)

Written by `benchmarks/throughput.py` (see its docstring for what each column measures).
Steps/s unless marked s (seconds, median of {results['repeats']} interleaved repeats);
batch = the config's `train.batch_size`. Targets: update / sb3 <= {TARGET_UPDATE_RATIO},
iteration / 1-core stepping <= {TARGET_ITERATION_RATIO}.

{table(results)}

"config": the task's experiment config as it is; "fast": float32 with the step direction
F^-1 g solved in float64 (`algorithm.direction_dtype`) and the Fisher matrix on every k-th
time step (about {FAST_FISHER_SAMPLES} samples or more), where the config differs:

{settings(results)}

Where an iteration's time goes (rollout and update of the last timed iteration; the rest is
the metrics row and the latest checkpoint), with the config's envs and, where the config
keeps them all in the trainer's process, with them in two shares over two processes. The
ratios divide by the random stepping timed in the trainer's process after each timed
iteration ({STEPPING_SAMPLE} steps at most, the median); the last column divides by the
stepping timed once at the task's start (the table's "env 1 core"), as runs before this
one did:

{breakdown(results)}

What the iteration target needs (`closing` in the script): two lower bounds on one
iteration from this run's numbers, neither counting the policy's forward passes or the
bookkeeping. "In turn" is Algorithm 1's order (collect, then update) with the batch stepped
on every core and the fast update; "overlapped" spreads the 1-core stepping and the
fast update perfectly over the cores (parts of the update, the value fits, would run
beside the next batch's collection):

{closing(results)}

Machine: {m['cpu_count']} cores ({m['processor'] or m['machine']}), torch {m['torch']},
OMP_NUM_THREADS={m['omp_num_threads']}, torch threads {m['torch_threads']}.
{load_note(results)} `uptime` at the start: `{results['uptime_start']}`; at the end:
`{m['uptime']}`. Ratios are from one run; absolute rates move with the load.
'''


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--quick', action='store_true', help='short check: batch 1000, '
                        'short stepping, one repeat')
    parser.add_argument('--tasks', nargs='+', choices=sorted(TASKS), default=list(TASKS))
    parser.add_argument('--repeats', type=int, default=None,
                        help='timed updates per variant (default 5, quick 1)')
    parser.add_argument('--iterations', type=int, default=None,
                        help='timed Trainer iterations (default 3, quick 1)')
    parser.add_argument('--env-steps', type=int, default=None,
                        help='random-action steps per stepping measurement '
                        '(default 20000, quick 2000)')
    parser.add_argument('--hopper-demos', default=None,
                        help="demonstrations for sparse_hopper (default: the config's "
                        'guidance.path)')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='config override for every task (repeatable)')
    parser.add_argument('--out-dir', default=str(RESULTS))
    parser.add_argument('--report-only', action='store_true',
                        help='rewrite throughput.md from the throughput.json in --out-dir')
    args = parser.parse_args()
    out = Path(args.out_dir)
    if args.report_only:
        results = read_json(out / 'throughput.json')
        write_text(out / 'throughput.md', report(results))
        print(table(results))
        return 0
    args.repeats = args.repeats or (1 if args.quick else 5)
    args.iterations = args.iterations or (1 if args.quick else 3)
    args.env_steps = args.env_steps or (2000 if args.quick else 20000)
    torch.set_num_threads(1)
    uptime_start = subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()
    results: Dict[str, Any] = {'quick': args.quick, 'repeats': args.repeats,
                               'iterations': args.iterations, 'env_steps': args.env_steps,
                               'uptime_start': uptime_start,
                               'load_start': os.getloadavg()[0], 'tasks': {}}
    with tempfile.TemporaryDirectory(prefix='throughput-') as workdir:
        for name in args.tasks:
            try:
                results['tasks'][name] = bench_task(name, TASKS[name], args, workdir)
            except (ConfigError, FileNotFoundError) as exc:
                msg = str(exc).splitlines()[0]
                print(f'{name}: skipped: {msg} (for sparse_hopper pass --hopper-demos PATH)',
                      file=sys.stderr)
                results['tasks'][name] = {'error': msg}
    results['machine'] = machine()
    write_json(out / 'throughput.json', results, indent=2)
    write_text(out / 'throughput.md', report(results))
    print(table(results))
    print(f"uptime: start {uptime_start}; end {results['machine']['uptime']}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
