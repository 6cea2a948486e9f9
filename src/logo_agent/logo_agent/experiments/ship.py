"""Measure a policy on a robot env (success rate, collision rate, time to goal); ship one.

    python -m logo_agent.experiments.ship POLICY [--env ID] [--episodes N] [--seed S]
        [--json OUT]
    python -m logo_agent.experiments.ship POLICY --ship OUT_STEM --task TASK
        [--projection 0 1 2]

``--ship`` writes OUT_STEM.npz (torch-free, for the policy node) and, for an uncensored
policy, OUT_STEM.pt (the checkpoint, for LOGO's guidance), both stamped with the task's
name and action table; ``--projection`` makes a censored policy for a larger task (the
3-dim behavior policy on the 9-dim obstacle task).

POLICY is a ``.npz`` (torch-free), a ``.pt`` checkpoint or a run directory. Episodes use
seeds ``seed .. seed + N - 1`` (the waypoint draw), the deterministic action (argmax, or drawn
from the policy with ``--stochastic``), and the env's sparse reward; the printed figures are
:func:`logo_agent.training.evaluation.summarize`'s (``time_to_goal``: the mean over successful
episodes of the controlled time [s] until the waypoint was reached).
"""
import argparse
import json
import logging
import os
import sys
from typing import Any, Dict, List, Optional

import gymnasium
from logo_agent.core.checkpoint import atomic_torch_save, load_checkpoint
from logo_agent.core.fileio import write_text
from logo_agent.core.inference import InferenceError, NumpyPolicy
from logo_agent.envs.robot import register
from logo_agent.tasks import load_task_config
from logo_agent.tasks.controller import ACTION_SELECTIONS
from logo_agent.training.evaluation import evaluate, for_json, summarize


LOG = logging.getLogger(__name__)


def evaluate_policy(policy: NumpyPolicy, env_id: str, episodes: int = 100, seed: int = 0,
                    env_kwargs: Optional[Dict[str, Any]] = None,
                    stochastic: bool = False) -> Dict[str, Any]:
    """Summarise ``episodes`` episodes of ``policy`` on ``env_id`` (training.evaluation).

    Deterministic (argmax, how the policy node drives) unless ``stochastic`` (actions drawn
    from the policy's distribution, how the trainer collects its batches).
    """
    register()
    env = gymnasium.make(env_id, **(env_kwargs or {}))
    try:
        policy.check(env_id, expect_obs_dim=env.observation_space.shape[0],
                     expect_actions=env.action_space.n)
        actions = 'sample' if stochastic else 'argmax'
        rows = evaluate(policy, env, episodes, seed, actions=actions)
    finally:
        env.close()
    return {'env_id': env_id, 'seed': seed, 'actions': actions, **summarize(rows)}


def choose_action_selection(argmax: Dict[str, Any], sampled: Dict[str, Any]) -> str:
    """Return the selection a policy does best with, from its two evaluations.

    'sample' only when sampling reaches more goals without more collisions; a tie keeps
    'argmax' (a deterministic robot is easier to predict and to debug).
    """
    better = sampled['success_rate'] > argmax['success_rate']
    safe = sampled.get('collision_rate', 0.0) <= argmax.get('collision_rate', 0.0)
    return 'sample' if better and safe else 'argmax'


def ship_policy(checkpoint: str, out_stem: str, task: str,
                projection: Optional[List[int]] = None,
                action_selection: Optional[str] = None) -> List[str]:
    """Write OUT_STEM.npz (and OUT_STEM.pt without projection); return the paths.

    ``action_selection`` ('argmax' or 'sample') is stamped into the policy's meta, where the
    policy node's default ``action_selection: auto`` reads it.
    """
    cfg = load_task_config(task)
    policy = NumpyPolicy.load(checkpoint)
    action = dict(policy.meta['action'], table=cfg.action_table.tolist())
    updates: Dict[str, Any] = {'task': cfg.name, 'action': action}
    if action_selection is not None:
        if action_selection not in ACTION_SELECTIONS:
            raise ValueError(f"action_selection: expected 'argmax' or 'sample', got "
                             f'{action_selection!r}')
        updates['action_selection'] = action_selection
    if projection is not None:
        updates['input_projection'] = [int(i) for i in projection]
        updates['observation'] = {'dim': cfg.observation_dim, 'names': cfg.observation_names}
    shipped = policy.with_meta(**updates)
    shipped.check(out_stem, expect_obs_dim=cfg.observation_dim, expect_task=cfg.name,
                  expect_actions=len(cfg.actions), expect_frame=cfg.frame)
    paths = [out_stem + '.npz']
    shipped.save_npz(paths[0])
    if projection is None:
        obj = load_checkpoint(checkpoint)
        obj['meta'] = dict(obj['meta'], **updates)  # no projection: task, action, selection
        obj.pop('trainer', None)  # the optimiser state is not part of a shipped policy
        atomic_torch_save(obj, out_stem + '.pt')
        os.chmod(out_stem + '.pt', 0o644)
        paths.append(out_stem + '.pt')
    return paths


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m logo_agent.experiments.ship',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('policy')
    parser.add_argument('--env', default='logo_agent/BulletWaypoint-v0')
    parser.add_argument('--episodes', type=int, default=100)
    parser.add_argument('--seed', type=int, default=1000)
    parser.add_argument('--json', help='also write the result to this JSON file')
    parser.add_argument('--stochastic', action='store_true',
                        help='sample actions from the policy instead of argmax')
    parser.add_argument('--ship', metavar='OUT_STEM', help='export instead of evaluating')
    parser.add_argument('--task', default='waypoint', help='task of the shipped policy')
    parser.add_argument('--projection', type=int, nargs='+', help='censored input indices')
    parser.add_argument('--selection', choices=('argmax', 'sample', 'measure'),
                        help="with --ship: stamp how the policy node's 'auto' picks actions; "
                        "'measure' evaluates both on --env first (--episodes, --seed)")
    args = parser.parse_args(argv)
    if args.ship:
        try:
            selection = args.selection
            if selection == 'measure':
                policy = NumpyPolicy.load(args.policy)
                both = [evaluate_policy(policy, args.env, args.episodes, args.seed,
                                        stochastic=s) for s in (False, True)]
                selection = choose_action_selection(*both)
                sys.stderr.write(f"argmax {both[0]['success_rate']:.2f}, sampled "
                                 f"{both[1]['success_rate']:.2f} success: {selection}\n")
            print('\n'.join(ship_policy(args.policy, args.ship, args.task, args.projection,
                                        selection)))
        except (InferenceError, ValueError) as err:
            sys.stderr.write(f'ship: {err}\n')
            return 2
        return 0
    try:
        policy = NumpyPolicy.load(args.policy)
        result = dict(evaluate_policy(policy, args.env, args.episodes, args.seed,
                                      stochastic=args.stochastic),
                      policy=os.path.abspath(args.policy))
    except (InferenceError, ValueError) as err:
        sys.stderr.write(f'ship: {err}\n')
        return 2
    text = json.dumps(for_json(result), indent=2)
    if args.json:
        write_text(args.json, text + '\n')
    print(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
