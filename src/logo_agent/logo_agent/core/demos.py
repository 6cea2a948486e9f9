"""Demonstration data: load (``.npz`` built in, bags via demo_recorder, Minari datasets), save.

``.npz`` files hold ``observations`` (N, d) and ``actions`` ((N,) int for discrete, (N, k)
float for continuous actions), and optionally ``terminals`` ((N,), at the last sample of
each episode: 1 (``TERMINAL_SUCCESS``) where it terminated at its goal, 2
(``TERMINAL_OTHER``) for any other termination, 3 (``TERMINAL_TRUNCATED``) where it ended
without terminating (a timeout), 0 elsewhere; a bool array means 2 for True), which the
discriminator's absorbing states count (without 3s, every episode is taken to have
terminated); nothing is unpickled (``allow_pickle=False``).

Bags come in two kinds, told apart per bag by whether a ``goal_pose`` topic holds messages:

- with goals (``logo record-demos``, a policy node driving to goals): each cmd_vel is a
  sample, observed against the latest goal in the odom frame, episodes at new goals;
- without (a person's teleoperated drive, ``ros2 bag record /odom /scan /cmd_vel``):
  hindsight goals (:mod:`demo_recorder.hindsight`): the drive splits at stops, gaps and
  pose jumps, each segment's goal is where it ends, and each sample is observed in the
  task frame anchored at its segment's start, as the policy node anchors each waypoint.
"""
import dataclasses
import logging
import os
from typing import List, NamedTuple, Optional, Tuple

from demo_recorder import goal_episodes, hindsight, reader
from demo_recorder.goal_episodes import episode_ends
from logo_agent.core.fileio import atomic_open
from logo_agent.tasks import load_task, RobotTask
import numpy as np


LOG = logging.getLogger(__name__)


class DemonstrationError(ValueError):
    """Demonstrations cannot be read or do not fit the task (one-line message)."""


#: ``terminals`` codes: the episode goes on, it terminated at its goal, it terminated
#: otherwise, it ended without a known termination (a timeout, or an end a bag cannot tell).
TERMINAL_NONE, TERMINAL_SUCCESS, TERMINAL_OTHER, TERMINAL_TRUNCATED = 0, 1, 2, 3
#: A ``guidance.path`` naming a local Minari dataset: ``minari:DATASET_ID``.
MINARI_PREFIX = 'minari:'
#: Which demonstration episodes of goal bags to keep (guidance.demo_episodes).
DEMO_EPISODES = ('all', 'reached')


class Demonstrations(NamedTuple):
    """Demonstration samples, and where and how their episodes terminated when known."""

    observations: np.ndarray          # (N, d) float64
    actions: np.ndarray               # (N,) int or (N, k) float
    terminals: Optional[np.ndarray]   # (N,) int8 TERMINAL_* codes, or None (unknown)


def _terminal_codes(values: np.ndarray, where: str) -> np.ndarray:
    values = np.asarray(values).reshape(-1)
    if values.dtype == bool:
        return np.where(values, TERMINAL_OTHER, TERMINAL_NONE).astype(np.int8)
    codes = values.astype(np.int8)
    if values.size and (not np.array_equal(codes, values) or codes.min() < 0
                        or codes.max() > TERMINAL_TRUNCATED):
        raise DemonstrationError(f'{where}: terminals must be bool or the codes 0 (none), '
                                 '1 (terminated at the goal), 2 (terminated otherwise), '
                                 '3 (ended without terminating)')
    return codes


def load_demonstrations(path: str, obs_columns: Optional[int] = None,
                        max_samples: Optional[int] = None, **kwargs
                        ) -> Tuple[np.ndarray, np.ndarray]:
    """Load (observations (N, d), actions) from ``path`` (see :func:`load_demonstration_set`)."""
    demos = load_demonstration_set(path, obs_columns, max_samples, **kwargs)
    return demos.observations, demos.actions


def load_demonstration_set(path: str, obs_columns: Optional[int] = None,
                           max_samples: Optional[int] = None, episodes: str = 'all',
                           **kwargs) -> Demonstrations:
    """Load observations (N, d), actions and episode terminations from ``path``.

    ``.npz``: keys ``observations`` and ``actions``, optionally ``terminals``. ``minari:ID``:
    a local Minari dataset (:mod:`logo_agent.core.minari_demos`), with terminals. A rosbag2
    directory or ``.mcap``/``.db3`` file is read by demo_recorder (``kwargs`` go to it): a
    hindsight segment terminates at its goal (the goal is where it ends); a goal episode
    at its goal when its last command was sent within the goal tolerance plus one control
    period's full-speed travel of it, and as ended without a known termination otherwise
    (``TERMINAL_TRUNCATED``: a bag does not tell
    a timeout from a collision). ``obs_columns`` keeps the first columns only (e.g. 9 of
    the 11 of the official -v2 InvertedDoublePendulum arrays). ``episodes`` ``'reached'``
    keeps only the goal episodes of bags that ended at their goal (a timeout in front of an
    obstacle demonstrates waiting, not the task; hindsight segments all end at their goal),
    and of an ``.npz`` the episodes whose last sample has the terminals code 1 (an ``.npz``
    without terminals codes is refused with it).
    """
    terminals = None
    path = os.fspath(path)
    if episodes not in DEMO_EPISODES:
        raise DemonstrationError(f"demo_episodes: expected 'all' or 'reached', got "
                                 f'{episodes!r}')
    minari_id = path[len(MINARI_PREFIX):] if path.startswith(MINARI_PREFIX) else None
    if minari_id is not None:
        obs, actions, terminals = _load_minari(minari_id)
    elif not os.path.exists(path):
        guide = os.path.join(os.path.dirname(path) or '.', 'README.md')
        hint = (f' ({guide} says how to make it)' if os.path.isfile(guide) else
                ' (record a bag with `logo record-demos` or `ros2 run demo_recorder record`, '
                'or roll a behavior policy out with `logo demos`)')
        raise DemonstrationError(f'{path}: no such demonstration file or bag{hint}')
    elif path.endswith('.npz'):
        try:
            with np.load(path, allow_pickle=False) as data:
                if 'observations' not in data or 'actions' not in data:
                    raise DemonstrationError(
                        f'{path}: needs arrays observations and actions, has '
                        f'{", ".join(data.files) or "none"}')
                obs = np.asarray(data['observations'], dtype=np.float64)
                actions = np.asarray(data['actions'])
                if 'terminals' in data:
                    terminals = _terminal_codes(data['terminals'], path)
        except DemonstrationError:
            raise
        except Exception as exc:  # noqa: B902 - any unreadable archive
            raise DemonstrationError(f'{path}: not a readable .npz ({exc})') from None
    elif os.path.isdir(path) or path.endswith(('.mcap', '.db3')):
        obs, actions, terminals = _load_bags(path, episodes=episodes, **kwargs)
    else:
        raise DemonstrationError(f'{path}: unknown demonstration format (use .npz or a bag)')
    if obs.ndim != 2 or obs.shape[0] == 0:
        raise DemonstrationError(f'{path}: observations must be a non-empty (N, d) array, '
                                 f'got shape {obs.shape}')
    if actions.shape[0] != obs.shape[0]:
        raise DemonstrationError(f'{path}: {obs.shape[0]} observations but '
                                 f'{actions.shape[0]} actions')
    if terminals is not None and terminals.shape[0] != obs.shape[0]:
        raise DemonstrationError(f'{path}: {obs.shape[0]} observations but '
                                 f'{terminals.shape[0]} terminals')
    if episodes == 'reached' and (path.endswith('.npz') or minari_id is not None):
        obs, actions, terminals = _reached_npz_episodes(obs, actions, terminals, path)
    if obs_columns is not None:
        if obs_columns > obs.shape[1]:
            raise DemonstrationError(f'{path}: asked for {obs_columns} observation columns, '
                                     f'the file has {obs.shape[1]}')
        obs = obs[:, :obs_columns]
    if max_samples is not None and max_samples < obs.shape[0]:
        obs, actions = obs[:max_samples], actions[:max_samples]
        if terminals is not None:  # the cut episode did not terminate where it was cut
            terminals = terminals[:max_samples]
    return Demonstrations(obs, actions, terminals)


def _load_minari(dataset: str) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a local Minari dataset (:mod:`logo_agent.core.minari_demos`)."""
    try:
        # lazy: minari is an optional extra (requirements-extras.txt)
        from logo_agent.core.minari_demos import load_minari, MinariError
    except ImportError:
        raise DemonstrationError(f'{MINARI_PREFIX}{dataset}: reading Minari datasets needs '
                                 'the minari package: pip install -r '
                                 'requirements-extras.txt') from None
    try:
        return load_minari(dataset)
    except MinariError as err:
        raise DemonstrationError(str(err)) from None


def _load_bags(path: str, task: Optional[str] = None, skip_stops: bool = True,
               alignment: Optional[str] = None, hindsight_rules: Optional[dict] = None,
               episodes: str = 'all', **kwargs) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Demonstration bags -> (observations, action indices, episode ends) through a task.

    ``task`` (a name or task YAML, e.g. the experiment's ``env.task``) supplies the
    observation function and the action table (nearest row). Bags with goals: ``skip_stops``
    drops zero commands (a policy node sends them while it waits: goal reached, stale
    sensors, the gap around a simulator reset); ``alignment`` defaults to ``'header'`` when
    the commands are TwistStamped (exact pairing with the odom each command answered), else
    ``'receive'``. Bags without goals: hindsight segments with
    ``HindsightRules.for_task(task, **hindsight_rules)``; each bag's segments and drops
    are logged. ``episodes``: see :func:`load_demonstration_set`.
    """
    if not reader.is_bag_path(path):
        raise DemonstrationError(f'{path}: not a rosbag2 bag (no metadata.yaml, .mcap or .db3)')
    if not task:
        raise DemonstrationError(f'{path}: a bag needs a task to turn messages into '
                                 'observations: set env.task (waypoint or obstacle)')
    try:
        robot_task = load_task(task)
    except (OSError, ValueError) as exc:
        raise DemonstrationError(f'{path}: task {task!r}: {exc}') from None
    try:
        if 'topics' not in kwargs:
            kwargs['topics'] = reader.TopicNames(namespace=reader.detect_namespace(path))
        goal_bags, drive_bags = _split_by_goals(path, kwargs['topics'])
        parts = []
        if goal_bags:
            data = _load_goal_bags(goal_bags, robot_task, skip_stops, alignment, **kwargs)
            codes = _goal_episode_terminals(data, robot_task, kwargs.get('projection'))
            data, codes = _drop_episodes_starting_at_goal(data, codes, robot_task,
                                                          kwargs.get('projection'), path)
            if episodes == 'reached':
                data, codes = _reached_episodes(data, codes, path)
            parts.append((data, codes))
        if drive_bags:
            data = _load_drive_bags(drive_bags, robot_task, hindsight_rules or {},
                                    kwargs.get('projection'), kwargs['topics'])
            ends = episode_ends(data.episode_ids)
            parts.append((data, np.where(ends, TERMINAL_SUCCESS, TERMINAL_NONE).astype(np.int8)))
    except reader.BagError as exc:
        raise DemonstrationError(str(exc)) from None
    except ValueError as exc:
        raise DemonstrationError(f'{path}: {exc}') from None
    obs = np.concatenate([p[0].observations for p in parts])
    actions = np.concatenate([p[0].actions for p in parts])
    ends = np.concatenate([p[1] for p in parts])
    return np.asarray(obs, dtype=np.float64), np.asarray(actions), ends


def _goal_episode_terminals(data: 'reader.Dataset', robot_task: RobotTask,
                            projection: Optional[List[int]]) -> np.ndarray:
    """TERMINAL_* codes of goal-bag episodes: at the goal if the last command was sent near it.

    Near: within the goal tolerance (per axis, as the task checks) plus the distance one
    control period covers at the fastest action. Any other end is ``TERMINAL_TRUNCATED``
    (ended, no termination known): a bag
    does not say whether the episode timed out (a truncation, not a termination; the
    policy node's front stop makes it the usual end in front of an obstacle) or collided.
    Needs the relative-position columns the tasks put first (observation columns 0 and 1,
    scaled by the boundary).
    """
    ends = episode_ends(data.episode_ids)
    if projection is not None and list(projection[:2]) != [0, 1]:
        LOG.warning('the demonstrations do not observe the offset to the goal (projection '
                    '%s): no episode end is known, the absorbing states learn from the '
                    "policy's samples only", list(projection))
        return np.full(ends.shape, TERMINAL_NONE, dtype=np.int8)
    codes = np.where(ends, TERMINAL_TRUNCATED, TERMINAL_NONE).astype(np.int8)
    codes[ends & _near_goal(data, robot_task)] = TERMINAL_SUCCESS
    return codes


def _near_goal(data: 'reader.Dataset', robot_task: RobotTask) -> np.ndarray:
    """(N,) bool: the sample's command was sent at its goal (``goal_episodes.at_goal``).

    Read from the relative-position columns the tasks put first (observation columns 0 and
    1, scaled by the boundary).
    """
    offsets = np.asarray(data.observations[:, :2], dtype=np.float64) * robot_task.config.boundary
    return goal_episodes.at_goal(offsets, task_parameters(robot_task))


def _keep(data: 'reader.Dataset', codes: np.ndarray, keep: np.ndarray
          ) -> Tuple['reader.Dataset', np.ndarray]:
    return dataclasses.replace(
        data, observations=data.observations[keep], actions=data.actions[keep],
        episode_ids=data.episode_ids[keep], commands=data.commands[keep],
        times=data.times[keep]), codes[keep]


def _drop_episodes_starting_at_goal(data: 'reader.Dataset', codes: np.ndarray,
                                    robot_task: RobotTask, projection: Optional[List[int]],
                                    path: str) -> Tuple['reader.Dataset', np.ndarray]:
    """Drop goal episodes already at their goal at their first sample.

    They demonstrate nothing: a goal at the robot's own position is how a recording stops
    the robot between episodes (the pipeline's episode cycler does so before each reset).
    """
    if projection is not None and list(projection[:2]) != [0, 1]:
        return data, codes
    ids = np.asarray(data.episode_ids)
    _, _, starts = goal_episodes.episode_outcomes(ids, _near_goal(data, robot_task))
    if not starts.any():
        return data, codes
    keep = ~starts
    LOG.info('%s: dropping %d goal episode(s) that start at their goal (%d samples)', path,
             len(np.unique(ids[starts])), int(starts.sum()))
    return _keep(data, codes, keep)


def _reached_episodes(data: 'reader.Dataset', codes: np.ndarray, path: str
                      ) -> Tuple['reader.Dataset', np.ndarray]:
    """Keep the samples of the goal episodes whose end is TERMINAL_SUCCESS."""
    ids = np.asarray(data.episode_ids)
    reached = np.unique(ids[codes == TERMINAL_SUCCESS])
    keep = np.isin(ids, reached)
    LOG.info('%s: %d of %d goal episodes reached their goal; keeping their %d of %d samples '
             '(demo_episodes: reached)', path, len(reached), len(np.unique(ids)),
             int(keep.sum()), len(ids))
    if not keep.any():
        raise DemonstrationError(f'{path}: no goal episode reached its goal, so '
                                 'demo_episodes: reached leaves nothing; use all')
    return _keep(data, codes, keep)


def _reached_npz_episodes(obs: np.ndarray, actions: np.ndarray,
                          terminals: Optional[np.ndarray], path: str
                          ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keep the .npz episodes (each ends at a nonzero terminals code) that end in code 1."""
    if terminals is None:
        raise DemonstrationError(f'{path}: demo_episodes reached needs the terminals codes of '
                                 'its episodes (1 at the last sample of an episode that '
                                 'reached its goal); add them or use all')
    ends = np.flatnonzero(terminals)
    episode = np.searchsorted(ends, np.arange(len(terminals)))  # samples after the last end
    reached = np.append(terminals[ends] == TERMINAL_SUCCESS, False)  # belong to no episode
    keep = reached[episode]
    LOG.info('%s: %d of %d episodes reached their goal; keeping their %d of %d samples '
             '(demo_episodes: reached)', path, int(reached.sum()), len(ends), int(keep.sum()),
             len(keep))
    if not keep.any():
        raise DemonstrationError(f'{path}: no episode reached its goal (terminals code 1), '
                                 'so demo_episodes: reached leaves nothing; use all')
    return obs[keep], actions[keep], terminals[keep]


def _split_by_goals(path: str, topics: 'reader.TopicNames') -> Tuple[List[str], List[str]]:
    """Return the bags under ``path`` with goal_pose messages, and those without."""
    goal_topic = topics.resolve('goal')
    with_goals, without = [], []
    for bag in reader.expand_bag_paths(path):
        info = reader.bag_info(bag)
        has = any(t.name == goal_topic and t.count > 0 for t in info.topics)
        (with_goals if has else without).append(str(bag))
    return with_goals, without


def _load_goal_bags(bags: List[str], robot_task: RobotTask, skip_stops: bool,
                    alignment: Optional[str], **kwargs) -> 'reader.Dataset':
    def observation(sample):
        if skip_stops and sample.command is not None and not np.any(sample.command):
            return None
        return robot_task.observation_from_sample(sample)

    if alignment is None:
        alignment = goal_episodes.default_alignment(bags, kwargs['topics'])
    return reader.load_dataset(
        bags, observation, robot_task.config.action_table, alignment=alignment,
        require=('odom', 'cmd_vel', 'goal') + (
            ('scan',) if robot_task.config.uses_lidar else ()), **kwargs)


def task_parameters(robot_task: RobotTask) -> 'hindsight.TaskParameters':
    """Return the task's parameters as demo_recorder's hindsight segmentation reads them."""
    cfg = robot_task.config
    return hindsight.TaskParameters(
        name=cfg.name, actions=tuple(cfg.actions), goal_tolerance=cfg.goal_tolerance,
        episode_seconds=cfg.episode_seconds, control_period=cfg.control_period,
        waypoint_x_range=tuple(cfg.waypoint_x_range), waypoint_y=cfg.waypoint_y,
        uses_lidar=cfg.uses_lidar, start_pose=tuple(cfg.start_pose))


def segment_anchor(robot_task: RobotTask, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Return the pose a hindsight segment's task frame is anchored at.

    The policy node's rule: :meth:`logo_agent.tasks.RobotTask.anchor`.
    """
    return robot_task.anchor(start, goal)


def hindsight_observation(robot_task: RobotTask, sample: 'reader.AlignedSample'
                          ) -> Optional[np.ndarray]:
    """Return the task's observation of a hindsight sample (pose, goal in its segment frame)."""
    anchor = segment_anchor(robot_task, sample.start, sample.goal)
    pose = robot_task.to_task_frame(sample.pose, anchor)
    goal = robot_task.to_task_frame((sample.goal[0], sample.goal[1], 0.0), anchor)
    return robot_task.observation_from_sample(dataclasses.replace(sample, pose=pose, goal=goal))


def _load_drive_bags(bags: List[str], robot_task: RobotTask, overrides: dict,
                     projection, topics) -> 'reader.Dataset':
    try:
        rules = hindsight.HindsightRules.for_task(task_parameters(robot_task), **overrides)
    except TypeError as exc:
        raise ValueError(f'hindsight_rules: {exc}') from None
    dataset, reports = hindsight.load_hindsight_dataset(
        bags, lambda sample: hindsight_observation(robot_task, sample), rules,
        robot_task.config.action_table, projection, topics)
    for bag, report in zip(bags, reports):
        LOG.info('%s: %s', bag, report.summary())
        if report.far_share > 0.2:
            LOG.warning('%s: %.0f%% of the commands are far from every action of the task '
                        '(more than %g grid steps): the nearest action misrepresents them',
                        bag, 100 * report.far_share, reader.FAR_ACTION_STEPS)
    return dataset


def save_demonstrations(path: str, observations: np.ndarray, actions: np.ndarray,
                        **extra: np.ndarray) -> None:
    """Write an ``.npz`` atomically."""
    with atomic_open(path) as stream:
        np.savez(stream, observations=np.asarray(observations), actions=np.asarray(actions),
                 **extra)
