"""``logo``: the plain command-line interface (no ROS graph needed).

Subcommands (each registered by a ``_add_<verb>`` function; add new verbs the same way):

* ``logo train CONFIG [--set key=value ...] [--run-dir DIR] [--resume]``
* ``logo eval RUN_DIR_OR_CHECKPOINT [--episodes N] [--env ID] [--seed S]``
* ``logo demos CHECKPOINT --out FILE.npz [--episodes N] [--samples N] [--env ID]``
* ``logo record-demos --task waypoint|obstacle --episodes N --out BAG`` (record_demos.py)
* ``logo pipeline --preset quick|paper [--out results]`` (pipeline.py)
* ``logo export RUN_OR_CHECKPOINT --format onnx|npz [--out FILE]`` (export.py)
* ``logo sweep CONFIG --space KEY=KIND:ARGS ... [--samples N] [--search optuna|grid]``
  (ray_engine.py; Ray Tune)
"""
import argparse
import json
import logging
import os
import sys
import time
from typing import Callable, List, Optional

from logo_agent.core.checkpoint import CheckpointError, load_checkpoint, policy_from_checkpoint
from logo_agent.core.config import ConfigError, load_config
from logo_agent.core.demos import DemonstrationError, save_demonstrations
from logo_agent.core.policies import limit_torch_threads
from logo_agent.experiments import export, pipeline, record_demos
from logo_agent.experiments.export import ExportError
from logo_agent.experiments.pipeline import PipelineError
from logo_agent.experiments.record_demos import RecordError
from logo_agent.training.demos import generate_demonstrations
from logo_agent.training.evaluation import evaluate, for_json, summarize
from logo_agent.training.rollout import make_env
from logo_agent.training.rundir import load_run_config, TrainError
from logo_agent.training.trainer import EVAL_SEED_OFFSET, train
import numpy as np

LOG = logging.getLogger('logo')


class CliError(Exception):
    """Reported as one line on stderr, exit status 2."""


def _cmd_train(args: argparse.Namespace) -> int:

    limit_torch_threads()
    if os.path.isdir(args.config):
        if not args.resume:
            raise CliError(f'{args.config} is a directory: pass a config file, or --resume '
                           'to continue that run')
        cfg = load_run_config(args.config, args.set or [])
        run_dir = args.run_dir or args.config
    else:
        cfg = load_config(args.config, args.set or [])
        run_dir = args.run_dir or os.path.join(
            'runs', f"{cfg.name}-seed{cfg.train.seed}-{time.strftime('%Y%m%d-%H%M%S')}")
    result = train(cfg, run_dir, resume=args.resume)
    print(json.dumps({'run_dir': os.path.abspath(run_dir), **result}))
    return 0


def _add_train(sub) -> None:
    p = sub.add_parser('train', help='train LOGO or a baseline from an experiment YAML',
                       description='Train from config/experiments/*.yaml; writes a run '
                       'directory (config.yaml, metrics.csv, checkpoints/, tensorboard/, '
                       'learning_curve.png).')
    p.add_argument('config', help='experiment YAML (or a run directory with --resume)')
    p.add_argument('--set', action='append', metavar='KEY=VALUE',
                   help='override a config value, e.g. --set train.seed=3 (repeatable)')
    p.add_argument('--run-dir', help='output directory (default runs/<name>-seed<S>-<time>)')
    p.add_argument('--resume', action='store_true',
                   help='continue the run in --run-dir from checkpoints/latest.pt')
    p.set_defaults(func=_cmd_train)


def _cmd_eval(args: argparse.Namespace) -> int:

    obj = load_checkpoint(args.target)
    policy, rms = policy_from_checkpoint(obj)
    meta = obj['meta']
    env_id = args.env or meta.get('eval_env_id') or meta['env_id']
    env = make_env(env_id)
    if int(np.prod(env.observation_space.shape)) != int(meta['observation']['dim']):
        raise CliError(f"{args.target}: checkpoint observes {meta['observation']['dim']} "
                       f'values but {env_id} gives {env.observation_space.shape}')
    try:
        result = summarize(evaluate(policy, env, args.episodes, args.seed, rms))
    finally:
        env.close()
    out = {'checkpoint': args.target, 'env_id': env_id, 'seed': args.seed,
           'actions': 'argmax', 'iteration': meta.get('iteration'), **result}
    print(json.dumps(for_json(out)))
    return 0


def _add_eval(sub) -> None:
    p = sub.add_parser('eval', help='evaluate a checkpoint deterministically',
                       description='Deterministic (mean-action) evaluation on the '
                       "checkpoint's evaluation env; prints one JSON line.")
    p.add_argument('target', help='run directory (uses checkpoints/best.pt) or checkpoint')
    p.add_argument('--episodes', type=int, default=10, help='episodes (default 10)')
    p.add_argument('--env', help='Gymnasium id to evaluate on (default: from the checkpoint)')
    p.add_argument('--seed', type=int, default=EVAL_SEED_OFFSET,
                   help='seed of the first episode (default %(default)s: the episodes a run '
                        'of train.seed 0 evaluates on)')
    p.set_defaults(func=_cmd_eval)


def _cmd_demos(args: argparse.Namespace) -> int:

    obs, actions, returns = generate_demonstrations(
        args.checkpoint, args.env, args.episodes, args.samples,
        deterministic=not args.stochastic, seed=args.seed)
    save_demonstrations(args.out, obs, actions, episode_returns=returns)
    print(json.dumps({'out': args.out, 'samples': int(obs.shape[0]),
                      'episodes': int(len(returns)),
                      'mean_return': float(np.mean(returns))}))
    return 0


def _add_demos(sub) -> None:
    p = sub.add_parser('demos', help='roll a behavior policy out into .npz demonstrations')
    p.add_argument('checkpoint', help='behavior policy checkpoint (or run directory)')
    p.add_argument('--out', required=True, help='output .npz')
    p.add_argument('--episodes', type=int, default=5, help='episodes (default 5)')
    p.add_argument('--samples', type=int, help='stop after this many samples')
    p.add_argument('--env', help='Gymnasium id (default: the checkpoint evaluation env)')
    p.add_argument('--stochastic', action='store_true', help='sample instead of mean action')
    p.add_argument('--seed', type=int, default=0)
    p.set_defaults(func=_cmd_demos)


def _cmd_record_demos(args: argparse.Namespace) -> int:
    try:
        print(json.dumps(record_demos.run_cli(args)))
    except RecordError as exc:
        raise CliError(str(exc)) from None
    return 0


def _add_record_demos(sub) -> None:
    p = sub.add_parser('record-demos', help='record demonstration bags: the behavior policy '
                       'node drives the sim node while the recorder records',
                       description='Start the sim node (lockstep), the policy node with the '
                       'shipped behavior policy, the recorder and an episode cycler; write a '
                       'rosbag2 of odom, scan, cmd_vel and goal_pose.')
    record_demos.add_arguments(p)
    p.set_defaults(func=_cmd_record_demos)


def _cmd_pipeline(args: argparse.Namespace) -> int:
    try:
        print(json.dumps(pipeline.run_cli(args)))
    except (PipelineError, RecordError) as exc:
        raise CliError(str(exc)) from None
    return 0


def _add_pipeline(sub) -> None:
    p = sub.add_parser('pipeline', help="reproduce the paper's TurtleBot experiments end to "
                       'end (REPORT.md, summary.json)',
                       description='Behavior policy, demonstration bags, LOGO and baselines '
                       'on both robot tasks in PyBullet, evaluation, report; resumable.')
    pipeline.add_arguments(p)
    p.set_defaults(func=_cmd_pipeline)


def _cmd_export(args: argparse.Namespace) -> int:
    try:
        print(json.dumps(export.export(args.target, args.format, args.out)))
    except ExportError as exc:
        raise CliError(str(exc)) from None
    return 0


def _add_export(sub) -> None:
    p = sub.add_parser('export', help='export a trained policy as ONNX or torch-free .npz',
                       description='ONNX: one graph from the raw observation (normaliser '
                       'inside) to the logits (discrete) or the mean (Box), meta in the '
                       "model's metadata. npz: the policy node's torch-free format.")
    p.add_argument('target', help='run directory (uses checkpoints/best.pt) or checkpoint')
    p.add_argument('--format', required=True, choices=export.FORMATS, help='onnx or npz')
    p.add_argument('--out', help='output file (default: beside the checkpoint, or '
                   'RUN_DIR/policy.<format>)')
    p.set_defaults(func=_cmd_export)


def _cmd_sweep(args: argparse.Namespace) -> int:
    limit_torch_threads()
    try:
        # lazy: Ray is an optional extra, imported only by logo sweep
        from logo_agent.experiments import ray_engine
    except ImportError:
        raise CliError('logo sweep needs Ray Tune and Optuna: pip install -r '
                       'requirements-extras.txt') from None
    name = args.name or os.path.splitext(os.path.basename(args.config))[0]
    try:
        result = ray_engine.sweep(
            args.config, args.space, args.samples, args.storage, name, search=args.search,
            metric=args.metric, mode=args.mode, overrides=args.set or [], resume=args.resume,
            address=args.address, seed=args.seed, max_concurrent=args.max_concurrent)
    except ray_engine.RayEngineError as exc:
        raise CliError(str(exc)) from None
    print(json.dumps(result, default=str))
    return 0


def _add_sweep(sub) -> None:
    p = sub.add_parser('sweep', help='hyperparameter search on Ray Tune (Optuna or a grid)',
                       description='One trial per sampled config, each a training run of 1 '
                       'CPU that reports every metrics row to Tune; resumable. Prints the '
                       'best config as JSON.')
    p.add_argument('config', help='experiment YAML')
    p.add_argument('--space', action='append', required=True, metavar='KEY=KIND:ARGS',
                   help='a searched key: uniform:LOW:HIGH, loguniform:LOW:HIGH, '
                   'randint:LOW:HIGH, choice:A,B,.. or grid:A,B,.. (repeatable), e.g. '
                   'guidance.delta_0=loguniform:0.001:0.1')
    p.add_argument('--samples', type=int, default=8,
                   help='trials (default 8; with --search grid: times every grid point)')
    p.add_argument('--search', choices=('optuna', 'grid'), default='optuna',
                   help="optuna: Optuna's TPE sampler (default); grid: every grid value, "
                   'the other keys drawn at random')
    p.add_argument('--metric', default='eval_return',
                   help='metrics.csv column to optimise (default eval_return)')
    p.add_argument('--mode', choices=('max', 'min'), default='max')
    p.add_argument('--set', action='append', metavar='KEY=VALUE',
                   help='override of every trial, e.g. --set train.iterations=20')
    p.add_argument('--storage', default='sweeps',
                   help='where the sweep and its run directories live (default sweeps/; on '
                   'several machines a path every node sees)')
    p.add_argument('--name', help='sweep name (default: the config file name)')
    p.add_argument('--resume', action='store_true', help='continue the sweep STORAGE/NAME')
    p.add_argument('--address', help='Ray cluster to join (default: start one here)')
    p.add_argument('--seed', type=int, default=0, help="the Optuna sampler's seed")
    p.add_argument('--max-concurrent', type=int, help='trials at a time (default: as many '
                   'as the cluster has CPUs)')
    p.set_defaults(func=_cmd_sweep)


SUBCOMMANDS: List[Callable] = [_add_train, _add_eval, _add_demos, _add_record_demos,
                               _add_pipeline, _add_export, _add_sweep]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='logo', description='LOGO training, evaluation and data tools without a ROS '
        'graph.')
    parser.add_argument('-v', '--verbose', action='store_true', help='debug logging')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    sub.required = True
    for add in SUBCOMMANDS:
        add(sub)
    return parser


def main(args: Optional[List[str]] = None) -> int:

    argv = sys.argv[1:] if args is None else args
    parsed = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if parsed.verbose else logging.INFO,
                        format='%(levelname)s %(name)s: %(message)s')
    errors = (CliError, ConfigError, CheckpointError, DemonstrationError, TrainError)
    try:
        return int(parsed.func(parsed) or 0)
    except errors as exc:
        sys.stderr.write(f'logo {parsed.command}: error: {exc}\n')
        return 2
    except KeyboardInterrupt:
        sys.stderr.write('logo: interrupted\n')
        return 130


if __name__ == '__main__':
    sys.exit(main())
