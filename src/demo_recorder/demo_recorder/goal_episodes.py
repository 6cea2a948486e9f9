"""Episodes of a bag with goals (``goal_pose``), as a training run reads them.

A goal bag is what ``logo record-demos`` writes: a policy node drives to each goal it is
sent, and each new goal starts an episode. Training reads it with three rules, kept here so
that ``inspect`` shows exactly what a run extracts:

* **Pairing** (:func:`default_alignment`): commands pair with the odom whose header stamp
  they carry when cmd_vel is TwistStamped and its stamps are on the odom's clock (a policy
  node stamps each command with the odom it answered); otherwise with the odom received
  last before them (a teleop stamps with its own clock).
* **At the goal** (:func:`at_goal`): a sample is at its goal when its pose is within the
  task's goal tolerance of it on each axis, plus the distance one control period covers at
  the task's fastest action (the command that reaches the goal is sent one period before).
  An episode *reached* its goal when its last command was sent at the goal. A bag does
  not say whether any other end was a timeout or a collision.
* **Stop goals** (:func:`episode_outcomes`): an episode at its goal from its first sample
  demonstrates nothing. A goal at the robot's own position is how a recording stops the
  robot between episodes, and such episodes are dropped.

Zero commands (a policy node waiting: goal reached, stale sensors, a reset) are skipped
before any of this, as training does.
"""
import dataclasses
import logging
from typing import List, Optional, Sequence, Tuple

from demo_recorder.hindsight import TaskParameters
from demo_recorder.reader import (
    bag_info, expand_bag_paths, header_stamp_span, iter_aligned_samples, PathLike,
    TopicNames,
)
import numpy as np

LOG = logging.getLogger(__name__)

#: Outcomes of a goal episode (:func:`episode_outcomes`).
REACHED, NOT_REACHED, STARTS_AT_GOAL = 'reached', 'not reached', 'starts at its goal'


def goal_reach(params: TaskParameters) -> float:
    """Per-axis distance [m] within which a command counts as sent at its goal."""
    fastest = float(np.max(np.abs(params.action_table[:, 0])))
    return params.goal_tolerance + fastest * params.control_period


def at_goal(offsets: np.ndarray, params: TaskParameters) -> np.ndarray:
    """(N,) bool: each (x, y) offset [m] from its goal, (N, 2), is within :func:`goal_reach`."""
    offsets = np.abs(np.asarray(offsets, dtype=np.float64).reshape(-1, 2))
    return np.all(offsets <= goal_reach(params), axis=1)


def episode_ends(episode_ids: np.ndarray) -> np.ndarray:
    """(N,) bool: True at the last sample of each episode (ids in recording order)."""
    ids = np.asarray(episode_ids).reshape(-1)
    ends = np.ones(ids.shape, dtype=bool)
    ends[:-1] = ids[1:] != ids[:-1]
    return ends


def episode_outcomes(episode_ids: np.ndarray, near: np.ndarray) -> Tuple[np.ndarray, ...]:
    """Outcome flags of each sample's episode, from per-sample ``near`` (:func:`at_goal`).

    Returns (ends, reached, starts_at_goal), each (N,) bool: ``ends`` marks each episode's
    last sample; ``reached`` is True on every sample of an episode whose last sample is near
    its goal; ``starts_at_goal`` on every sample of an episode whose first sample is.
    """
    ids = np.asarray(episode_ids).reshape(-1)
    near = np.asarray(near, dtype=bool)
    ends = episode_ends(ids)
    first = np.roll(ends, 1)  # an episode starts after the previous one's end
    reached = np.isin(ids, ids[ends & near])
    starts = np.isin(ids, ids[first & near])
    return ends, reached, starts


def stamped_commands(path: PathLike, topics: TopicNames = TopicNames()) -> bool:
    """Whether every bag under ``path`` records cmd_vel as TwistStamped."""
    name = topics.resolve('cmd_vel')
    types = [t.msgtype for bag in expand_bag_paths(path) for t in bag_info(bag).topics
             if t.name == name]
    return bool(types) and all(t.endswith('TwistStamped') for t in types)


def one_clock(bag: PathLike, topics: TopicNames = TopicNames()) -> bool:
    """Whether the bag's command stamps lie within its odom stamps (one clock, 1 s slack)."""
    commands = header_stamp_span(bag, topics.resolve('cmd_vel'))
    odom = header_stamp_span(bag, topics.resolve('odom'))
    return bool(commands and odom and odom[0] - 1.0 <= commands[0]
                and commands[1] <= odom[1] + 1.0)


def default_alignment(bags: Sequence[PathLike], topics: TopicNames = TopicNames()) -> str:
    """'header' when every bag has TwistStamped commands on the odom's clock, else 'receive'."""
    for bag in bags:
        if not stamped_commands(bag, topics):
            return 'receive'
        if not one_clock(bag, topics):
            LOG.info('%s: cmd_vel and odom header stamps are on different clocks: pairing by '
                     'receive time', bag)
            return 'receive'
    return 'header'


@dataclasses.dataclass(frozen=True)
class GoalEpisode:
    """One goal episode of a bag, as training reads it."""

    #: Episode index within the bag.
    index: int
    #: Goal position (odom frame) [m].
    goal: Tuple[float, float]
    #: Samples (non-zero commands paired with an odom).
    samples: int
    #: Distance [m] from the goal at the first sample.
    start_distance: float
    #: Distance [m] from the goal at the last sample.
    end_distance: float
    #: REACHED, NOT_REACHED or STARTS_AT_GOAL.
    outcome: str


def goal_episodes(bag: PathLike, params: TaskParameters, topics: TopicNames = TopicNames(),
                  alignment: Optional[str] = None) -> List[GoalEpisode]:
    """Read one goal bag's episodes as training does (zero commands skipped, rules above)."""
    alignment = alignment or default_alignment([bag], topics)
    require = ('odom', 'cmd_vel', 'goal') + (('scan',) if params.uses_lidar else ())
    ids: List[int] = []
    offsets: List[np.ndarray] = []
    goals: List[np.ndarray] = []
    for sample in iter_aligned_samples(bag, topics, alignment=alignment, require=require):
        if sample.goal is None or not np.any(sample.command):
            continue
        ids.append(sample.episode)
        offsets.append(sample.pose[:2] - sample.goal[:2])
        goals.append(sample.goal[:2])
    if not ids:
        return []
    id_array, offset_array = np.asarray(ids), np.stack(offsets)
    ends, reached, starts = episode_outcomes(id_array, at_goal(offset_array, params))
    episodes = []
    begin = 0
    for end in np.flatnonzero(ends):
        outcome = (STARTS_AT_GOAL if starts[end] else REACHED if reached[end]
                   else NOT_REACHED)
        episodes.append(GoalEpisode(
            index=int(id_array[end]), goal=tuple(float(v) for v in goals[end]),
            samples=int(end - begin + 1),
            start_distance=float(np.hypot(*offset_array[begin])),
            end_distance=float(np.hypot(*offset_array[end])), outcome=outcome))
        begin = end + 1
    return episodes
