"""Hindsight goals: a goal-less teleoperated drive becomes task-like episodes; pure, no rclpy.

A robot owner's demonstrations are usually plain ``ros2 bag record /odom /scan /cmd_vel``
runs: one long drive with pauses, no goals, no episode markers, no resets. This module
turns such a drive into (start, goal) episodes that look like the task's own:

1. **Pairing.** Each odom message is one candidate sample, paired with the latest command
   received before it (:func:`demo_recorder.reader.iter_odom_samples`).
2. **Drives.** The odom stream splits into drives at *time gaps* (no odom for
   ``gap_seconds``) and *pose jumps* (consecutive odom poses ``jump_distance`` or
   ``jump_angle`` apart: an odometry reset or a teleport).
3. **Stops.** Within a drive, the robot standing still (within ``still_distance`` and
   ``still_angle`` of where it stopped) for ``stop_seconds`` or longer ends a segment; the
   samples of the stop are dropped. Each segment's goal is where it ends.
4. **Cuts.** A segment longer than a task episode is cut into pieces whose goals are their
   ends, the way the task draws waypoints: walking from the piece's start, the piece ends
   at the first pose that is ``reach_distance`` (the task's distance to its waypoint line,
   1 m) away in the direction ``reach_bearing`` of the start's frame (the direction of the
   task's waypoints from its start: 90 degrees to the left for the shipped tasks, which put
   x_w ~ U[-1, 1], y_w = 1 beside a robot facing +x), or ``max_distance`` (the farthest
   waypoint the task draws, sqrt(2) m) away, or ``max_seconds`` (the task's episode length,
   20 s) later. A last piece shorter than ``min_distance`` joins the piece before it when the
   joined goal is still within ``max_distance`` and ``max_seconds``; otherwise the two are
   split into halves of equal path length. Either way the drive's real end (the stop)
   stays a goal.
5. **Samples.** In each piece, samples are thinned to one per ``sample_period`` (the task's
   control period) and dropped when the command is older than ``command_timeout`` (or there
   is none yet), when the task needs a scan and the latest is older than ``scan_timeout``,
   or when the robot is already within ``goal_tolerance`` of the goal on both axes of the
   piece's frame (the task's success square, in the frame its episode starts in: the
   episode ends there). A piece is dropped when its goal is nearer than ``min_distance`` or fewer
   than ``min_samples`` samples remain.

Every odom message is counted once: kept in a segment, or dropped with one reason
(:data:`DROP_REASONS`). The thresholds are the fields of :class:`HindsightRules`, derived
from the task's parameters (:class:`TaskParameters`, read from ``config/tasks/<name>.yaml``
by :func:`load_task_parameters`, the one place here that knows that file's format).
"""
import dataclasses
import math
import os
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple, Union

from demo_recorder.reader import (
    action_distances, AlignedSample, BagError, build_dataset, Dataset, expand_bag_paths,
    FAR_ACTION_STEPS, iter_odom_samples, OdomSample, TopicNames,
)
import numpy as np
import yaml

PathLike = Union[str, Path]

#: Why a sample is not in the dataset, in the order the checks apply.
DROP_REASONS = (
    'between control periods',   # thinned to one sample per control period
    'stopped',                   # part of a stop (still for stop_seconds or longer)
    'no command yet',            # no cmd_vel received before this odom
    'command stale',             # latest cmd_vel older than command_timeout
    'scan stale',                # task needs a scan; none, or older than scan_timeout
    'at the goal',               # already within goal_tolerance of the segment's goal
    'segment too short',         # goal nearer than min_distance
    'segment too few samples',   # fewer than min_samples kept
)


#: Thinning keeps a sample when this fraction of sample_period has passed since the last
#: kept one: every 2nd odom at 20 Hz, every 3rd at 30 Hz, each of a jittery 10 Hz odom.
THIN_FRACTION = 0.75


class TaskFileError(ValueError):
    """A task YAML cannot be found or read (one line naming the file)."""


@dataclasses.dataclass(frozen=True)
class TaskParameters:
    """What hindsight segmentation and action mapping need of a robot task."""

    #: Task name (waypoint, obstacle).
    name: str
    #: The discrete action table: rows of (v [m/s], omega [rad/s]).
    actions: Tuple[Tuple[float, float], ...]
    #: Per-axis reach tolerance [m].
    goal_tolerance: float = 0.05
    #: Episode length [s] (truncation).
    episode_seconds: float = 20.0
    #: Seconds per action.
    control_period: float = 0.1
    #: x_w of a waypoint in the task frame [m].
    waypoint_x_range: Tuple[float, float] = (-1.0, 1.0)
    #: y_w of a waypoint in the task frame [m].
    waypoint_y: float = 1.0
    #: Whether the observation needs a scan (lidar_sectors > 0).
    uses_lidar: bool = False
    #: The robot's start (x, y, yaw) in the task frame (the paper's: the origin facing +x).
    start_pose: Tuple[float, float, float] = (0.0, 0.0, 0.0)

    def _offset(self, x_w: float) -> Tuple[float, float]:
        return x_w - self.start_pose[0], self.waypoint_y - self.start_pose[1]

    @property
    def action_table(self) -> np.ndarray:
        return np.asarray(self.actions, dtype=np.float64)

    @property
    def nearest_waypoint(self) -> float:
        """Distance [m] of the nearest waypoint the task draws (1 m for the shipped tasks)."""
        low, high = (x - self.start_pose[0] for x in self.waypoint_x_range)
        along = 0.0 if low <= 0.0 <= high else min(abs(low), abs(high))
        return math.hypot(along, self.waypoint_y - self.start_pose[1])

    @property
    def farthest_waypoint(self) -> float:
        """Distance [m] of the farthest waypoint the task draws (sqrt(2) m)."""
        return max(math.hypot(*self._offset(x)) for x in self.waypoint_x_range)

    @property
    def waypoint_cone(self) -> Tuple[float, float]:
        """(centre, half-width) [rad] of the waypoints' bearings off the start heading."""
        return waypoint_cone(self.start_pose, self.waypoint_x_range, self.waypoint_y)

    @property
    def waypoint_bearing(self) -> float:
        """Direction [rad, CCW from the start heading] of the waypoint line's centre.

        pi/2 for the shipped tasks: the waypoints lie to the left of a robot facing +x.
        """
        return self.waypoint_cone[0]

    @property
    def waypoint_reach(self) -> float:
        """Distance [m] from the start to the waypoint line's centre (1 m)."""
        return math.hypot(*self._offset(0.5 * sum(self.waypoint_x_range)))


def waypoint_cone(start_pose: Sequence[float], x_range: Sequence[float], y_w: float
                  ) -> Tuple[float, float]:
    """Return (centre, half-width) [rad] of the waypoints' bearings off the start heading.

    The bearings of (x_w, y_w), x_w in ``x_range``, seen from ``start_pose``: (pi/2, pi/4)
    for the shipped tasks (45 to 135 degrees to the left), (0, pi/4) with the start facing +y.
    """
    x0, y0, yaw0 = (float(v) for v in start_pose)
    low, high = (float(v) for v in x_range)

    def bearing(x_w: float) -> float:
        return math.atan2(float(y_w) - y0, x_w - x0) - yaw0

    centre = _wrap(bearing(0.5 * (low + high)))
    return centre, max(abs(_wrap(bearing(x_w) - centre)) for x_w in (low, high))


def cone_anchor(start: Sequence[float], goal: Sequence[float], cone: Tuple[float, float]
                ) -> np.ndarray:
    """Return the pose whose task frame a goal is tracked in, from a robot at ``start``.

    ``start`` itself when the goal's bearing lies inside ``cone`` (:func:`waypoint_cone`);
    otherwise the start position with its heading turned so that the goal lies at the cone's
    centre. The task (``logo_agent.tasks.RobotTask.anchor``), the policy node and the
    hindsight segments all use this rule.
    """
    x0, y0, yaw0 = (float(v) for v in start[:3])
    centre, half = cone
    bearing = math.atan2(float(goal[1]) - y0, float(goal[0]) - x0)
    if abs(_wrap(bearing - yaw0 - centre)) <= half + 1e-9:
        return np.array([x0, y0, yaw0])
    return np.array([x0, y0, _wrap(bearing - centre)])


def task_config_dir() -> Path:
    """Return the directory of the task YAMLs (``config/tasks``).

    Looked up in order: ``$LOGO_CONFIG_DIR/tasks``; the ``config`` next to the package
    sources (development and ``--symlink-install`` builds); the package's
    ``share/demo_recorder/config`` (plain installs, found directly or through the ament index).
    """
    candidates: List[Path] = []
    env = os.environ.get('LOGO_CONFIG_DIR')
    if env:
        candidates.append(Path(env) / 'tasks')
    here = Path(__file__).resolve().parent
    candidates.append(here.parent / 'config' / 'tasks')
    candidates.append(here.parents[3] / 'share' / 'demo_recorder' / 'config' / 'tasks')
    for candidate in candidates:
        if candidate.is_dir():
            return candidate
    try:
        # optional: ament_index exists only where ROS is installed
        from ament_index_python.packages import get_package_share_directory
        share = Path(get_package_share_directory('demo_recorder')) / 'config' / 'tasks'
        if share.is_dir():
            return share
    except Exception:  # noqa: B902 - ament index missing or package not installed
        pass
    raise TaskFileError(f'cannot find config/tasks (tried {", ".join(map(str, candidates))}); '
                        'set LOGO_CONFIG_DIR or pass a task YAML path')


def load_task_parameters(name_or_path: str) -> TaskParameters:
    """Read ``config/tasks/<name>.yaml`` (or a YAML path): its ``task:`` section."""
    path = Path(name_or_path)
    if path.suffix not in ('.yaml', '.yml'):
        path = task_config_dir() / f'{name_or_path}.yaml'
    try:
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
    except OSError as exc:
        raise TaskFileError(f'{path}: cannot read task file ({exc.strerror or exc}); '
                            'use --task waypoint, obstacle or a task YAML path') from None
    except yaml.YAMLError as exc:
        raise TaskFileError(f'{path}: not valid YAML ({" ".join(str(exc).split())})') from None
    task = data.get('task') if isinstance(data, dict) else None
    if not isinstance(task, dict):
        raise TaskFileError(f'{path}: expected a mapping with a "task:" section')
    try:
        actions = tuple((float(v), float(w)) for v, w in task['actions'])
        low, high = (float(v) for v in task.get('waypoint_x_range', (-1.0, 1.0)))
        start = tuple(float(v) for v in task.get('start_pose', (0.0, 0.0, 0.0)))
        if len(start) != 3:
            raise ValueError('start_pose: expected [x, y, yaw]')
        params = TaskParameters(
            name=str(task.get('name', path.stem)), actions=actions,
            goal_tolerance=float(task.get('goal_tolerance', 0.05)),
            episode_seconds=float(task.get('episode_seconds', 20.0)),
            control_period=float(task.get('control_period', 0.1)),
            waypoint_x_range=(low, high), waypoint_y=float(task.get('waypoint_y', 1.0)),
            uses_lidar=int(task.get('lidar_sectors', 0)) > 0, start_pose=start)
    except (KeyError, TypeError, ValueError) as exc:
        raise TaskFileError(f'{path}: task.actions, waypoint_x_range, start_pose or a number is '
                            'malformed '
                            f'({" ".join(str(exc).split())})') from None
    if len(actions) < 1:
        raise TaskFileError(f'{path}: task.actions is empty')
    return params


@dataclasses.dataclass(frozen=True)
class HindsightRules:
    """Thresholds that turn a goal-less drive into episodes (see the module docstring).

    :meth:`for_task` derives the task-shaped ones from a task's parameters; the rest are
    TurtleBot3 facts (odom at 20 Hz, teleop at 10 Hz, at most 0.22 m/s and 2.84 rad/s).
    """

    #: A still robot for this long [s] ends a segment (a person's pause at a goal).
    stop_seconds: float = 1.0
    #: Still: within this distance [m] of where the robot stopped.
    still_distance: float = 0.01
    #: Still: within this heading change [rad] of where the robot stopped.
    still_angle: float = 0.05
    #: No odom for this long [s] splits the drive (5 periods of a 10 Hz odom).
    gap_seconds: float = 0.5
    #: Consecutive odom poses farther apart [m] split the drive: a reset or teleport (a Burger
    #: covers at most 0.11 m in gap_seconds).
    jump_distance: float = 0.15
    #: ... or turned more than this [rad] (2.84 rad/s x 0.5 s = 1.42).
    jump_angle: float = 1.5
    #: A command older than this [s] is stale (5 periods of a 10 Hz teleop); raise it, or use inf,
    #: for a teleop that publishes only on a key press.
    command_timeout: float = 0.5
    #: A scan older than this [s] is stale (the policy node's sensor timeout).
    scan_timeout: float = 0.5
    #: One sample per this many seconds (the task's control period); 0 keeps every odom.
    sample_period: float = 0.1
    #: Samples within this distance [m] of the goal on both axes of the piece's start frame are
    #: dropped (the task's success square and tolerance).
    goal_tolerance: float = 0.05
    #: Cut when the robot is this far [m] from the piece's start in the direction ``reach_bearing``
    #: (the task's distance to its waypoint line).
    reach_distance: float = 1.0
    #: That direction [rad, CCW from the start's heading]: the task's waypoint bearing (pi/2: to
    #: the left, for the shipped tasks; 0: straight ahead), the centre of its waypoint cone.
    reach_bearing: float = math.pi / 2
    #: Half-width [rad] of the task's waypoint cone (the episode frame's anchor rule).
    cone_half_width: float = math.pi / 4
    #: The task's start heading in its own frame [rad] (the square's axes).
    start_yaw: float = 0.0
    #: Cut when it is this far [m] from the start (the task's farthest waypoint).
    max_distance: float = math.sqrt(2.0)
    #: Cut after this long [s] (the task's episode length).
    max_seconds: float = 20.0
    #: Drop a segment whose goal is nearer [m] (half the task's nearest waypoint, 1 m).
    min_distance: float = 0.5
    #: Drop a segment with fewer samples (1 s of control periods).
    min_samples: int = 10
    #: The task observes the lidar: samples need a fresh scan.
    needs_scan: bool = False

    def __post_init__(self) -> None:
        for name in ('stop_seconds', 'still_distance', 'still_angle', 'gap_seconds',
                     'jump_distance', 'jump_angle', 'command_timeout', 'scan_timeout',
                     'reach_distance', 'max_distance', 'max_seconds'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0 and not math.isnan(value)):
                raise ValueError(f'HindsightRules.{name}: expected a positive number, got '
                                 f'{value!r}')
        for name in ('sample_period', 'goal_tolerance', 'min_distance', 'min_samples'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value >= 0):
                raise ValueError(f'HindsightRules.{name}: expected a number >= 0, got '
                                 f'{value!r}')

    @classmethod
    def for_task(cls, task: TaskParameters, **overrides: Any) -> 'HindsightRules':
        """Rules shaped like ``task``'s episodes; ``overrides`` replace any field."""
        values: Dict[str, Any] = {
            'sample_period': task.control_period, 'goal_tolerance': task.goal_tolerance,
            'reach_distance': task.waypoint_reach, 'reach_bearing': task.waypoint_cone[0],
            'cone_half_width': task.waypoint_cone[1], 'start_yaw': task.start_pose[2],
            'max_distance': task.farthest_waypoint,
            'max_seconds': task.episode_seconds, 'min_distance': 0.5 * task.nearest_waypoint,
            'min_samples': max(1, int(round(1.0 / task.control_period))),
            'needs_scan': task.uses_lidar}
        values.update(overrides)
        return cls(**values)


@dataclasses.dataclass(frozen=True, eq=False)
class Segment:
    """One hindsight episode: a start pose, the goal where the robot got to, the samples."""

    #: Segment number in the bag (kept segments only).
    index: int
    #: Drive it belongs to (drives split at gaps and jumps).
    drive: int
    #: (3,) odom pose where the segment starts (its task frame's anchor).
    start: np.ndarray
    #: (3,) odom pose where it ends: the goal.
    goal: np.ndarray
    #: The kept samples, in time order.
    samples: Tuple[OdomSample, ...]
    start_time: float
    end_time: float
    #: Distance driven [m].
    path_length: float
    #: Why it ends: stop, gap, jump, end of bag, or a cut (reach, distance, time, halves).
    end: str

    @property
    def seconds(self) -> float:
        return self.end_time - self.start_time

    @property
    def distance(self) -> float:
        """Straight-line distance start -> goal [m]."""
        return float(math.hypot(*(self.goal[:2] - self.start[:2])))

    @property
    def goal_ahead(self) -> Tuple[float, float]:
        """(ahead, left) of the goal in the start's frame [m]."""
        return in_frame(self.start, self.goal[:2])


@dataclasses.dataclass
class HindsightReport:
    """What :func:`segment_drive` made of one bag."""

    segments: List[Segment]
    #: Odom messages dropped, per reason in DROP_REASONS.
    dropped: Dict[str, int]
    odom_messages: int
    drives: int
    #: Kept samples whose command is more than FAR_ACTION_STEPS from every action.
    far_commands: int = 0
    #: Kept samples per action-table row.
    action_counts: Optional[np.ndarray] = None

    @property
    def samples(self) -> int:
        return sum(len(s.samples) for s in self.segments)

    @property
    def far_share(self) -> float:
        return self.far_commands / self.samples if self.samples else 0.0

    def summary(self) -> str:
        """One line: segments, samples, far commands, drops per reason."""
        drops = ', '.join(f'{n} {r}' for r, n in self.dropped.items() if n) or 'none'
        return (f'{len(self.segments)} segments from {self.drives} drives, {self.samples} of '
                f'{self.odom_messages} odom samples kept ({100 * self.far_share:.1f}% of '
                f'their commands far from every action); dropped: {drops}')


def in_frame(pose: Sequence[float], point: Sequence[float]) -> Tuple[float, float]:
    """(ahead, left) [m] of an odom-frame point in the frame of ``pose`` (x, y, yaw)."""
    dx, dy = float(point[0]) - float(pose[0]), float(point[1]) - float(pose[1])
    c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
    return c * dx + s * dy, -s * dx + c * dy


def success_frame(start: Sequence[float], goal: Sequence[float], rules: 'HindsightRules'
                  ) -> Tuple[float, float, float]:
    """Return the pose whose axes a piece's success square lies along (see :func:`at_goal`).

    A piece of a drive is an episode starting at the pose ``start``; its task frame is
    anchored at :func:`cone_anchor` (the task's waypoint cone, ``rules.reach_bearing`` +-
    ``rules.cone_half_width``) and turned by the task's start heading ``rules.start_yaw``.
    """
    anchor = cone_anchor(start, goal, (rules.reach_bearing, rules.cone_half_width))
    return float(anchor[0]), float(anchor[1]), float(anchor[2]) - float(rules.start_yaw)


def at_goal(frame: Sequence[float], goal: Sequence[float], point: Sequence[float],
            tolerance: float) -> bool:
    """Return whether ``point`` passes the task's success test for ``goal``.

    The task (``logo_agent.tasks.task``) ends an episode in success when the robot is within
    ``tolerance`` of its waypoint on each axis of the task frame: a square, not a circle,
    along the axes of ``frame`` (:func:`success_frame`).
    """
    goal_ahead, goal_left = in_frame(frame, goal[:2])
    ahead, left = in_frame(frame, point[:2])
    return abs(goal_ahead - ahead) <= tolerance and abs(goal_left - left) <= tolerance


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _drives(odoms: Sequence[OdomSample], rules: HindsightRules) -> List[Tuple[int, int, str]]:
    """(first, last, end reason) index ranges of the drives (split at gaps and jumps)."""
    drives = []
    first = 0
    for i in range(1, len(odoms)):
        a, b = odoms[i - 1], odoms[i]
        reason = None
        if b.time - a.time >= rules.gap_seconds:
            reason = 'gap'
        elif (math.hypot(*(b.pose[:2] - a.pose[:2])) > rules.jump_distance
              or abs(_wrap(float(b.pose[2] - a.pose[2]))) > rules.jump_angle):
            reason = 'jump'
        if reason:
            drives.append((first, i - 1, reason))
            first = i
    drives.append((first, len(odoms) - 1, 'end of bag'))
    return drives


def _still(a: OdomSample, b: OdomSample, rules: HindsightRules) -> bool:
    return (math.hypot(*(b.pose[:2] - a.pose[:2])) <= rules.still_distance
            and abs(_wrap(float(b.pose[2] - a.pose[2]))) <= rules.still_angle)


def _moves(odoms: Sequence[OdomSample], first: int, last: int, end: str,
           rules: HindsightRules, stopped: List[int]) -> List[Tuple[int, int, str]]:
    """Split a drive at its stops: (start, goal index, end) of each motion.

    The samples of each stop but its last (which starts the next motion) go to ``stopped``.
    """
    moves = []
    start = first
    anchor = first
    for j in range(first + 1, last + 2):
        if j <= last and _still(odoms[anchor], odoms[j], rules):
            continue
        if odoms[j - 1].time - odoms[anchor].time >= rules.stop_seconds:
            if anchor > start:
                moves.append((start, anchor, 'stop'))
            stopped.extend(range(anchor, j - 1))
            start = j - 1
        anchor = j
    if last > start:
        moves.append((start, last, end))
    elif start == last:
        stopped.append(last)
    return moves


def _cut(odoms: Sequence[OdomSample], start: int, goal: int, end: str,
         rules: HindsightRules) -> List[Tuple[int, int, str]]:
    """Cut one motion into task-sized pieces (start, goal index, end reason)."""
    pieces = []
    p = start
    for j in range(start + 1, goal + 1):
        ahead, left = in_frame(odoms[p].pose, odoms[j].pose[:2])
        along = ahead * math.cos(rules.reach_bearing) + left * math.sin(rules.reach_bearing)
        reason = None
        if along >= rules.reach_distance:
            reason = 'cut: reach'
        elif math.hypot(ahead, left) >= rules.max_distance:
            reason = 'cut: distance'
        elif odoms[j].time - odoms[p].time >= rules.max_seconds:
            reason = 'cut: time'
        if reason and j < goal:
            pieces.append((p, j, reason))
            p = j
    pieces.append((p, goal, end))
    if len(pieces) >= 2:
        a, tail = pieces[-2][0], pieces[-1][0]
        if _distance(odoms, tail, goal) < rules.min_distance:
            # too short a tail: join it to the piece before when the joined goal is still one
            # the task could draw, else split the two into halves of equal path length
            if (_distance(odoms, a, goal) < rules.max_distance
                    and odoms[goal].time - odoms[a].time < rules.max_seconds):
                pieces[-2:] = [(a, goal, end)]
            else:
                steps = [_distance(odoms, k, k + 1) for k in range(a, goal)]
                arc = np.concatenate([[0.0], np.cumsum(steps)])
                mid = a + int(np.searchsorted(arc, arc[-1] / 2.0))
                if a < mid < goal:
                    pieces[-2:] = [(a, mid, 'cut: halves'), (mid, goal, end)]
    return pieces


def _distance(odoms: Sequence[OdomSample], i: int, j: int) -> float:
    return float(math.hypot(*(odoms[j].pose[:2] - odoms[i].pose[:2])))


def segment_drive(odoms: Sequence[OdomSample], rules: HindsightRules,
                  action_table: Optional[np.ndarray] = None) -> HindsightReport:
    """Segments and drop counts of one bag's odom samples (see the module docstring)."""
    dropped = dict.fromkeys(DROP_REASONS, 0)
    stopped: List[int] = []
    segments: List[Segment] = []
    drives = _drives(odoms, rules) if odoms else []
    accounted = 0
    for drive, (first, last, end) in enumerate(drives):
        for start, goal, reason in [piece for move in _moves(odoms, first, last, end, rules,
                                                             stopped)
                                    for piece in _cut(odoms, *move, rules)]:
            accounted += goal - start
            kept: List[OdomSample] = []
            reasons: Dict[str, int] = {}
            last_time = -math.inf
            goal_pose = odoms[goal].pose
            frame = success_frame(odoms[start].pose, goal_pose, rules)
            for sample in odoms[start:goal]:
                why = None
                if sample.time - last_time < THIN_FRACTION * rules.sample_period:
                    why = 'between control periods'
                elif sample.command is None:
                    why = 'no command yet'
                elif sample.command_age > rules.command_timeout:
                    why = 'command stale'
                elif rules.needs_scan and (sample.scan is None
                                           or sample.scan_age > rules.scan_timeout):
                    why = 'scan stale'
                elif at_goal(frame, goal_pose, sample.pose, rules.goal_tolerance):
                    why = 'at the goal'
                if why is None:
                    kept.append(sample)
                    last_time = sample.time
                else:
                    reasons[why] = reasons.get(why, 0) + 1
            distance = math.hypot(*(goal_pose[:2] - odoms[start].pose[:2]))
            short = ('segment too short' if distance < rules.min_distance else
                     'segment too few samples' if len(kept) < rules.min_samples else None)
            if short:
                reasons = {short: goal - start}
                kept = []
            for why, count in reasons.items():
                dropped[why] += count
            if kept:
                path = sum(math.hypot(*(odoms[k + 1].pose[:2] - odoms[k].pose[:2]))
                           for k in range(start, goal))
                segments.append(Segment(
                    index=len(segments), drive=drive, start=odoms[start].pose.copy(),
                    goal=goal_pose.copy(), samples=tuple(kept), start_time=odoms[start].time,
                    end_time=odoms[goal].time, path_length=float(path), end=reason))
    dropped['stopped'] += len(stopped)
    # the goal sample of a drive's last piece belongs to no piece: count it as its end
    leftover = len(odoms) - accounted - len(stopped)
    dropped['at the goal'] += max(0, leftover)
    report = HindsightReport(segments=segments, dropped=dropped, odom_messages=len(odoms),
                             drives=len(drives))
    if action_table is not None and report.samples:
        commands = np.stack([s.command for seg in segments for s in seg.samples])
        index, distance = action_distances(commands, action_table)
        report.far_commands = int(np.sum(distance > FAR_ACTION_STEPS))
        report.action_counts = np.bincount(index, minlength=len(action_table))
    return report


def hindsight_segments(bag_path: PathLike, rules: HindsightRules,
                       topics: TopicNames = TopicNames(),
                       action_table: Optional[np.ndarray] = None) -> HindsightReport:
    """Read one bag's odom samples and segment them (BagError for an unusable bag)."""
    require = ('odom', 'cmd_vel') + (('scan',) if rules.needs_scan else ())
    odoms = list(iter_odom_samples(bag_path, topics, require=require))
    return segment_drive(odoms, rules, action_table)


def segment_samples(report: HindsightReport) -> List[AlignedSample]:
    """Return the report's kept samples as AlignedSamples.

    Each sample's goal is its segment's goal, ``start`` the segment's start and
    ``episode`` its index.
    """
    return [AlignedSample(time=s.time, pose=s.pose, twist=s.twist, scan=s.scan, goal=seg.goal,
                          command=s.command, episode=seg.index,
                          scan_geometry=s.scan_geometry, start=seg.start)
            for seg in report.segments for s in seg.samples]


def load_hindsight_dataset(bag_paths: Union[PathLike, Iterable[PathLike]],
                           observation_fn: Callable[[AlignedSample], Optional[np.ndarray]],
                           rules: HindsightRules,
                           action_table: Optional[Sequence[Sequence[float]]] = None,
                           projection: Optional[Sequence[int]] = None,
                           topics: TopicNames = TopicNames()
                           ) -> Tuple[Dataset, List[HindsightReport]]:
    """(dataset, one report per bag) of goal-less drives, through hindsight segments.

    ``observation_fn`` gets AlignedSamples whose ``goal`` is the segment's goal and
    ``start`` its start pose (anchor the task frame there); see
    :func:`demo_recorder.reader.load_dataset` for the other arguments.
    """
    table = None if action_table is None else np.asarray(action_table, dtype=np.float64)
    reports = []
    sources = []
    for path in expand_bag_paths(bag_paths):
        report = hindsight_segments(path, rules, topics, table)
        if not report.segments:
            raise BagError(f'{path}: no usable segment in the drive ({report.summary()}); '
                           'drive at least a metre between pauses')
        reports.append(report)
        sources.append((path, segment_samples(report)))
    return build_dataset(sources, observation_fn, action_table, projection), reports
