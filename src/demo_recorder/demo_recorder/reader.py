"""Read rosbag2 demonstrations into (observation, action) datasets; pure, no rclpy.

A demonstration bag holds a robot's ``odom`` (nav_msgs/Odometry), ``scan``
(sensor_msgs/LaserScan), ``cmd_vel`` (geometry_msgs/Twist or TwistStamped) and
``goal_pose`` (geometry_msgs/PoseStamped). Every ``cmd_vel`` message is one
sample: the state it was chosen in is the latest odom, scan and goal received
*before* it (bag receive time, or header stamps with ``alignment='header'``).

``load_dataset`` turns the samples of one or many bags into arrays through an
observation function the caller passes in (the task's ``o(s)``), maps each
command to the nearest row of a discrete action table when one is given, and
keeps only the observation indices in ``projection`` (censored demonstrations).

Bags are read with ``rosbags``: rosbag2 directories with metadata versions up to 9
(what Jazzy's ``ros2 bag record`` writes), MCAP or sqlite3 storage, or a bare
``.mcap``/``.db3`` file. Every problem surfaces as :class:`BagError` with a
one-line message that names the bag and says what to do.
"""
import dataclasses
import math
from pathlib import Path
from typing import Callable, Dict, Iterable, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np
import yaml


PathLike = Union[str, Path]

ODOM_TYPE = 'nav_msgs/msg/Odometry'
SCAN_TYPE = 'sensor_msgs/msg/LaserScan'
GOAL_TYPE = 'geometry_msgs/msg/PoseStamped'
TWIST_TYPE = 'geometry_msgs/msg/Twist'
TWIST_STAMPED_TYPE = 'geometry_msgs/msg/TwistStamped'
ACCEPTED_TYPES = {
    'odom': (ODOM_TYPE,),
    'scan': (SCAN_TYPE,),
    'cmd_vel': (TWIST_TYPE, TWIST_STAMPED_TYPE),
    'goal': (GOAL_TYPE,),
}
REPAIR_HINT = 'ros2 run demo_recorder inspect --repair'


class BagError(Exception):
    """A bag cannot be used; the message is one line naming the bag and the fix."""


@dataclasses.dataclass(frozen=True)
class TopicNames:
    """Topics of a demonstration; relative names resolve against ``namespace``."""

    #: nav_msgs/Odometry: pose and measured twist.
    odom: str = 'odom'
    #: sensor_msgs/LaserScan (optional in the bag).
    scan: str = 'scan'
    #: geometry_msgs/Twist or TwistStamped: the demonstrated action.
    cmd_vel: str = 'cmd_vel'
    #: geometry_msgs/PoseStamped (optional in the bag).
    goal: str = 'goal_pose'
    #: Namespace of relative names, e.g. ``robot1``.
    namespace: str = ''

    def __post_init__(self) -> None:
        for field in ('odom', 'scan', 'cmd_vel', 'goal'):
            value = getattr(self, field)
            if not isinstance(value, str) or not value.strip('/'):
                raise ValueError(f'TopicNames.{field}: expected a topic name, got {value!r}')

    def resolve(self, field: str) -> str:
        """Absolute topic name of ``field`` (``odom``, ``scan``, ``cmd_vel``, ``goal``)."""
        name = getattr(self, field)
        if name.startswith('/'):
            return name
        namespace = self.namespace.strip('/')
        return f'/{namespace}/{name}' if namespace else f'/{name}'


@dataclasses.dataclass(frozen=True, eq=False)
class AlignedSample:
    """One demonstrated decision: the command and the latest state received before it."""

    #: Time of the command [s] (bag receive time, or header stamp with alignment='header').
    time: float
    #: (3,) x [m], y [m], yaw [rad] from the latest odom.
    pose: np.ndarray
    #: (2,) measured v [m/s], omega [rad/s] from that odom.
    twist: np.ndarray
    #: (beams,) float32 ranges [m] of the latest scan, as recorded, or None.
    scan: Optional[np.ndarray]
    #: (3,) x, y, yaw of the latest goal_pose, or None before the first goal.
    goal: Optional[np.ndarray]
    #: (2,) commanded v [m/s], omega [rad/s] of this cmd_vel.
    command: np.ndarray
    #: Episode index within the bag: a new goal (or a gap, see episode_gap) starts one.
    episode: int = 0
    #: (angle_min, angle_increment, range_min, range_max) of that scan, or None.
    scan_geometry: Optional[Tuple[float, float, float, float]] = None
    #: (3,) odom pose the episode started at (hindsight segments of a goal-less drive, see
    #: :mod:`demo_recorder.hindsight`), or None (goal_pose bags: the odom frame).
    start: Optional[np.ndarray] = None


@dataclasses.dataclass(frozen=True, eq=False)
class OdomSample:
    """One odom message with the latest command, scan and goal received before it."""

    #: Receive time of the odom [s] (bag timestamp).
    time: float
    #: (3,) x [m], y [m], yaw [rad].
    pose: np.ndarray
    #: (2,) measured v [m/s], omega [rad/s].
    twist: np.ndarray
    #: (2,) v, omega of the latest cmd_vel received before this odom, or None.
    command: Optional[np.ndarray]
    #: Seconds since that command was received (inf without one).
    command_age: float
    #: (beams,) float32 ranges of the latest scan, or None.
    scan: Optional[np.ndarray] = None
    #: (angle_min, angle_increment, range_min, range_max) of that scan, or None.
    scan_geometry: Optional[Tuple[float, float, float, float]] = None
    #: Seconds since that scan was received (inf without one).
    scan_age: float = math.inf
    #: (3,) x, y, yaw of the latest goal_pose, or None.
    goal: Optional[np.ndarray] = None


@dataclasses.dataclass(frozen=True, eq=False)
class Dataset:
    """State-action arrays for the discriminator (or behaviour cloning)."""

    #: (N, d) float32 observations, after the projection.
    observations: np.ndarray
    #: (N,) int64 rows of the action table, or (N, 2) float32 (v, omega).
    actions: np.ndarray
    #: (N,) int64 episode index, unique across all bags read.
    episode_ids: np.ndarray
    #: (N, 2) float32 recorded (v, omega), whatever ``actions`` holds.
    commands: np.ndarray
    #: (N,) float64 command time [s].
    times: np.ndarray
    #: Bag paths read, in order.
    sources: Tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.observations.shape[0])


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Heading (rotation about z) of a unit quaternion, in (-pi, pi]."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def action_scale(table: np.ndarray) -> np.ndarray:
    """(2,) grid step of an action table: per column, the smallest gap between its values.

    Commands are compared with table rows in grid steps, so v and omega count alike: on
    the shipped 3 x 5 tables one step is 0.11 m/s of v and 0.75 rad/s of omega. A column
    with a single value uses its magnitude (or 1).
    """
    table = np.asarray(table, dtype=np.float64).reshape(-1, 2)
    scale = np.ones(2)
    for col in range(2):
        values = np.unique(table[:, col])
        gaps = np.diff(values)
        gaps = gaps[gaps > 1e-12]
        if gaps.size:
            scale[col] = float(gaps.min())
        elif abs(values[0]) > 0:
            scale[col] = abs(float(values[0]))
    return scale


def action_distances(commands: np.ndarray, table: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """(nearest row index (N,), distance to it in grid steps (N,)) of (v, omega) commands.

    The metric is Euclidean after dividing each column by :func:`action_scale`. A command
    anywhere inside a regular grid is at most 0.71 steps from a row (half a step on both
    axes); :data:`FAR_ACTION_STEPS` marks the ones the table cannot express.
    """
    commands = np.asarray(commands, dtype=np.float64).reshape(-1, 2)
    table = np.asarray(table, dtype=np.float64)
    diff = (commands[:, None, :] - table[None, :, :]) / action_scale(table)
    squared = np.einsum('nkd,nkd->nk', diff, diff)
    index = np.argmin(squared, axis=1)
    return index.astype(np.int64), np.sqrt(squared[np.arange(len(index)), index])


#: A command farther than this from every table row [grid steps] is "far": the nearest
#: action misrepresents it (e.g. 2.84 rad/s against a table that stops at 1.5, or driving
#: backwards against one that only goes forward).
FAR_ACTION_STEPS = 1.0


def nearest_action(commands: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Index of the nearest table row for each (v, omega) command (:func:`action_distances`)."""
    return action_distances(commands, table)[0]


def _stamp(header) -> float:
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def _pose3(pose) -> np.ndarray:
    q = pose.orientation
    return np.array([pose.position.x, pose.position.y,
                     yaw_from_quaternion(q.x, q.y, q.z, q.w)], dtype=np.float64)


def _open_reader(path: Path, typestore):
    """Open an AnyReader on ``path`` or raise BagError with the reason and the fix."""
    # lazy: rosbags only where bags are read (the policy node imports this module, not rosbags)
    from rosbags.highlevel import AnyReader

    if not path.exists():
        raise BagError(f'{path}: no such bag (expected a rosbag2 directory, .mcap or .db3)')
    if path.is_dir() and not (path / 'metadata.yaml').exists():
        storage = sorted(path.glob('*.mcap')) + sorted(path.glob('*.db3'))
        if storage:
            raise BagError(f'{path}: metadata.yaml is missing, the recording was not finalised '
                           f'(killed?); run `{REPAIR_HINT} {path}`')
        raise BagError(f'{path}: not a rosbag2 directory (no metadata.yaml, .mcap or .db3)')
    reader = AnyReader([path], default_typestore=typestore)
    try:
        reader.open()
    except Exception as exc:  # rosbags, sqlite, struct and yaml errors all mean: unreadable
        text = _one_line(exc)
        if 'Serialization format' in text:
            hint = 'only cdr-serialized bags can be read'
        elif 'Could not parse' in text:
            hint = ('a message definition stored in the bag does not parse (service events?); '
                    'record only the topics the demonstration needs')
        else:
            hint = f'if the recorder was killed run `{REPAIR_HINT} {path}`'
        raise BagError(f'{path}: cannot read bag ({text}); {hint}') from None
    return reader


def _close_quietly(reader) -> None:
    """Close a reader whose state mangled metadata may have broken (close must not raise)."""
    try:
        reader.close()
    except Exception:  # noqa: B902 - the bag's error (if any) is already being reported
        pass


def _one_line(exc: BaseException) -> str:
    text = ' '.join(str(exc).split()) or type(exc).__name__
    return text if len(text) < 200 else text[:197] + '...'


def _jazzy_typestore():
    from rosbags.typesys import get_typestore, Stores  # lazy: see _open_reader
    return get_typestore(Stores.ROS2_JAZZY)


def _select_connections(reader, path: Path, topics: TopicNames,
                        required: Sequence[str]) -> Dict[str, list]:
    """Pick the connections of each field, check types, raise on missing topics."""
    selected: Dict[str, list] = {}
    available = sorted({c.topic for c in reader.connections})
    for field, accepted in ACCEPTED_TYPES.items():
        name = topics.resolve(field)
        conns = [c for c in reader.connections if c.topic == name]
        for conn in conns:
            if conn.msgtype not in accepted:
                raise BagError(f'{path}: topic {name} has type {conn.msgtype}, expected '
                               f'{" or ".join(accepted)}; record the right topic or set '
                               f'the {field} topic name')
        if not conns and field in required:
            types = ' or '.join(accepted)
            elsewhere = sorted({c.topic for c in reader.connections if c.msgtype in accepted})
            hint = (f'{types} is on {", ".join(elsewhere)}: set the {field} topic name'
                    if elsewhere else f'record it or set the {field} topic name')
            raise BagError(f'{path}: no topic {name} ({field}: {types}) in the bag; topics: '
                           f'{", ".join(available) or "none"}; {hint}')
        selected[field] = conns
    return selected


def iter_aligned_samples(bag_path: PathLike, topics: TopicNames = TopicNames(), *,
                         alignment: str = 'receive',
                         episode_gap: Optional[float] = None,
                         episode_jump: Optional[float] = None,
                         require: Sequence[str] = ('odom', 'cmd_vel')
                         ) -> Iterator[AlignedSample]:
    """Yield one :class:`AlignedSample` per ``cmd_vel`` message of one bag, in time order.

    Args:
        bag_path: rosbag2 directory, or a bare ``.mcap``/``.db3`` file.
        topics: topic names to read.
        alignment: ``'receive'`` pairs each command with the latest odom/scan/goal
            *received* before it (bag timestamps: the middleware's arrival times);
            ``'header'`` uses header stamps instead and needs TwistStamped commands:
            a policy that stamps its command with the stamp of the odom it acted on
            aligns exactly, whatever order the recorder received them in. (A policy
            answering within a millisecond can be received before the odom it
            answers, as the recorder is the second subscriber of that odom: the
            receive order then pairs it with the previous odom.)
        episode_gap: start a new episode when commands are further apart [s].
        episode_jump: start a new episode when consecutive odom positions are further
            apart [m] (a simulator reset teleports the robot back to its start).
        require: topics that must be present (``odom``, ``scan``, ``cmd_vel``, ``goal``).

    Commands received before the first odom are skipped (no state to pair them with).
    Raises BagError for a missing topic, a wrong type, an empty bag or a corrupt file.
    """
    if alignment not in ('receive', 'header'):
        raise ValueError(f"alignment: expected 'receive' or 'header', got {alignment!r}")
    path = Path(bag_path)
    typestore = _jazzy_typestore()
    reader = _open_reader(path, typestore)
    try:
        selected = _select_connections(reader, path, topics, tuple(require) + ('cmd_vel',))
        if alignment == 'header' and any(c.msgtype == TWIST_TYPE for c in selected['cmd_vel']):
            raise BagError(f"{path}: alignment='header' needs TwistStamped commands, "
                           f'{topics.resolve("cmd_vel")} is Twist; use alignment=\'receive\'')
        field_of = {c.id: field for field, conns in selected.items() for c in conns}
        conns = [c for group in selected.values() for c in group]
        yield from _align(_events(reader, path, conns, field_of, alignment), path,
                          episode_gap, episode_jump)
    finally:
        _close_quietly(reader)


def _events(reader, path: Path, conns: list, field_of: Dict[int, str], alignment: str
            ) -> Iterator[Tuple[str, float, object]]:
    """Yield decoded (field, time, payload) in processing order.

    Receive alignment streams the bag in timestamp order. Header alignment reads the
    whole bag and orders it by header stamps, a state message before a command with
    the same stamp, so a command matches the state it was stamped with even when the
    recorder received that state after the command.
    """
    stamped: List[Tuple[float, int, int, str, object]] = []
    try:
        for index, (conn, timestamp, raw) in enumerate(reader.messages(connections=conns)):
            field = field_of[conn.id]
            msg = reader.deserialize(raw, conn.msgtype)
            if field == 'cmd_vel':
                twist = msg.twist if conn.msgtype == TWIST_STAMPED_TYPE else msg
                payload = np.array([twist.linear.x, twist.angular.z], dtype=np.float64)
            elif field == 'odom':
                payload = _odom_arrays(msg)
            elif field == 'scan':
                payload = (np.asarray(msg.ranges, dtype=np.float32),
                           (float(msg.angle_min), float(msg.angle_increment),
                            float(msg.range_min), float(msg.range_max)))
            else:
                payload = _pose3(msg.pose)
            if alignment == 'receive':
                yield field, timestamp * 1e-9, payload
            else:
                stamped.append((_stamp(msg.header), int(field == 'cmd_vel'), index, field,
                                payload))
    except BagError:
        raise
    except Exception as exc:
        raise BagError(f'{path}: corrupt bag ({_one_line(exc)}); run '
                       f'`{REPAIR_HINT} {path}` to salvage what is readable') from None
    stamped.sort(key=lambda item: item[:3])
    for time, _, _, field, payload in stamped:
        yield field, time, payload


def _align(events: Iterator[Tuple[str, float, object]], path: Path,
           episode_gap: Optional[float], episode_jump: Optional[float] = None
           ) -> Iterator[AlignedSample]:
    odom = None
    scan = None
    scan_geometry = None
    goal = None
    commands = 0
    yielded = 0
    episode = 0
    new_goal = False
    last_command_time: Optional[float] = None
    for field, time, payload in events:
        if field == 'cmd_vel':
            commands += 1
            if odom is None:
                continue
            if (yielded and (new_goal or (
                    episode_gap is not None and last_command_time is not None
                    and time - last_command_time > episode_gap))):
                episode += 1
            last_command_time = time
            new_goal = False
            yielded += 1
            yield AlignedSample(time=time, pose=odom[0], twist=odom[1], scan=scan,
                                goal=goal, command=payload, episode=episode,
                                scan_geometry=scan_geometry)
        elif field == 'odom':
            if (episode_jump is not None and odom is not None
                    and math.hypot(*(payload[0][:2] - odom[0][:2])) > episode_jump):
                new_goal = True  # teleported: a reset, so a new episode
            odom = payload
        elif field == 'scan':
            scan, scan_geometry = payload
        else:
            new_goal = new_goal or (goal is not None and not np.array_equal(payload, goal))
            goal = payload
    if commands == 0:
        raise BagError(f'{path}: empty bag, no cmd_vel messages; record while something '
                       f'publishes commands')
    if yielded == 0:
        raise BagError(f'{path}: {commands} cmd_vel messages but no odom before any of '
                       f'them; record odom too')


def iter_odom_samples(bag_path: PathLike, topics: TopicNames = TopicNames(), *,
                      require: Sequence[str] = ('odom', 'cmd_vel')) -> Iterator[OdomSample]:
    """Yield one :class:`OdomSample` per ``odom`` message of one bag, in receive order.

    The pairing for bags of a teleoperated drive: the robot moves on whatever command it
    last received, whatever rate the teleop publishes at (its own rate, or only on a key
    press), so each odom is paired with the latest ``cmd_vel`` (and ``scan``, ``goal_pose``)
    *received* before it, with that command's age; the caller decides when a command is
    too old to trust. Bag timestamps (receive times) are used, not header stamps: a teleop
    stamps its TwistStamped with its own clock (turtlebot3's with wall time), not the
    odom's.

    Raises BagError for a missing topic, a wrong type, a bag with no odom or no cmd_vel
    messages, or a corrupt file.
    """
    path = Path(bag_path)
    reader = _open_reader(path, _jazzy_typestore())
    try:
        selected = _select_connections(reader, path, topics, tuple(require))
        field_of = {c.id: field for field, conns in selected.items() for c in conns}
        conns = [c for group in selected.values() for c in group]
        command = scan = geometry = goal = None
        command_time = scan_time = -math.inf
        odoms = commands = 0
        for field, time, payload in _events(reader, path, conns, field_of, 'receive'):
            if field == 'cmd_vel':
                command, command_time = payload, time
                commands += 1
            elif field == 'scan':
                (scan, geometry), scan_time = payload, time
            elif field == 'goal':
                goal = payload
            else:
                odoms += 1
                yield OdomSample(time=time, pose=payload[0], twist=payload[1], command=command,
                                 command_age=time - command_time, scan=scan,
                                 scan_geometry=geometry, scan_age=time - scan_time, goal=goal)
        if odoms == 0:
            raise BagError(f'{path}: no odom messages (topic {topics.resolve("odom")} is '
                           f'empty); record while the robot publishes odometry')
        if commands == 0:
            raise BagError(f'{path}: no cmd_vel messages (topic {topics.resolve("cmd_vel")} '
                           f'is empty); record while the teleop publishes commands')
    finally:
        _close_quietly(reader)


def header_stamp_span(bag_path: PathLike, topic: str) -> Optional[Tuple[float, float]]:
    """(first, last) header stamp [s] of a stamped topic's messages, or None without any.

    Tells whether two topics stamp on one clock (a policy node copying the odom stamp into
    its TwistStamped) or not (a teleop stamping with its own clock). Zero stamps (a message
    that answers no state, e.g. a stop sent before the first odom) carry no clock and are
    left out.
    """
    path = Path(bag_path)
    reader = _open_reader(path, _jazzy_typestore())
    try:
        conns = [c for c in reader.connections if c.topic == topic]
        first = last = None
        try:
            for conn, _, raw in reader.messages(connections=conns):
                stamp = _stamp(reader.deserialize(raw, conn.msgtype).header)
                if stamp == 0:
                    continue
                first = stamp if first is None else min(first, stamp)
                last = stamp if last is None else max(last, stamp)
        except Exception as exc:
            raise BagError(f'{path}: corrupt bag ({_one_line(exc)})') from None
        return None if first is None else (first, last)
    finally:
        _close_quietly(reader)


def _odom_arrays(msg) -> Tuple[np.ndarray, np.ndarray]:
    twist = msg.twist.twist
    return (_pose3(msg.pose.pose),
            np.array([twist.linear.x, twist.angular.z], dtype=np.float64))


def expand_bag_paths(bag_paths: Union[PathLike, Iterable[PathLike]]) -> List[Path]:
    """Bag paths from one path or many; a folder of bags expands to its bags, sorted."""
    if isinstance(bag_paths, (str, Path)):
        bag_paths = [bag_paths]
    result: List[Path] = []
    for item in bag_paths:
        path = Path(item)
        if path.is_dir() and not (path / 'metadata.yaml').exists() and not any(
                path.glob('*.mcap')) and not any(path.glob('*.db3')):
            children = sorted(p for p in path.iterdir() if p.is_dir() and (
                (p / 'metadata.yaml').exists() or any(p.glob('*.mcap')) or any(p.glob('*.db3'))))
            if children:
                result.extend(children)
                continue
        result.append(path)
    if not result:
        raise BagError('no bag paths given')
    return result


def load_dataset(bag_paths: Union[PathLike, Iterable[PathLike]],
                 observation_fn: Callable[[AlignedSample], Optional[np.ndarray]],
                 action_table: Optional[Sequence[Sequence[float]]] = None,
                 projection: Optional[Sequence[int]] = None,
                 topics: TopicNames = TopicNames(), *,
                 alignment: str = 'receive',
                 episode_gap: Optional[float] = None,
                 episode_jump: Optional[float] = None,
                 require: Sequence[str] = ('odom', 'cmd_vel')) -> Dataset:
    """(observation, action) arrays from demonstration bags.

    Args:
        bag_paths: one bag, several, or a folder of bags (each bag's episodes are
            numbered after the previous bag's).
        observation_fn: the task's observation of a sample; None skips the sample
            (e.g. no goal yet).
        action_table: (K, 2) rows of (v, omega); when given, ``actions`` are the indices
            of the nearest rows (see :func:`nearest_action`), else the raw commands.
        projection: observation indices kept (censoring), e.g. ``[0, 1, 2]``.
        topics, alignment, episode_gap, episode_jump, require: see
            :func:`iter_aligned_samples`.
    """
    paths = expand_bag_paths(bag_paths)
    return build_dataset(
        [(path, iter_aligned_samples(path, topics, alignment=alignment, episode_gap=episode_gap,
                                     episode_jump=episode_jump, require=require))
         for path in paths], observation_fn, action_table, projection,
        empty_hint='was goal_pose recorded?')


def build_dataset(sources: Iterable[Tuple[Path, Iterable[AlignedSample]]],
                  observation_fn: Callable[[AlignedSample], Optional[np.ndarray]],
                  action_table: Optional[Sequence[Sequence[float]]] = None,
                  projection: Optional[Sequence[int]] = None,
                  empty_hint: str = '') -> Dataset:
    """Arrays of (bag path, samples) pairs; each bag's episodes numbered after the last's.

    See :func:`load_dataset` for ``observation_fn``, ``action_table`` and ``projection``;
    ``empty_hint`` ends the error raised when no sample has an observation.
    """
    table = None
    if action_table is not None:
        table = np.asarray(action_table, dtype=np.float64)
        if table.ndim != 2 or table.shape[1] != 2 or table.shape[0] == 0:
            raise ValueError(f'action_table: expected (K, 2) rows of (v, omega), got shape '
                             f'{table.shape}')
    observations: List[np.ndarray] = []
    commands: List[np.ndarray] = []
    times: List[float] = []
    episodes: List[int] = []
    paths: List[Path] = []
    episode_base = 0
    seen = 0
    dim: Optional[int] = None
    for path, samples in sources:
        paths.append(path)
        last = -1
        for sample in samples:
            seen += 1
            obs = observation_fn(sample)
            if obs is None:
                continue
            obs = np.asarray(obs, dtype=np.float32).reshape(-1)
            if dim is None:
                dim = obs.shape[0]
            elif obs.shape[0] != dim:
                raise BagError(f'{path}: observation_fn returned {obs.shape[0]} values at '
                               f't={sample.time:.3f}, earlier samples had {dim}')
            observations.append(obs)
            commands.append(sample.command)
            times.append(sample.time)
            episodes.append(episode_base + sample.episode)
            last = max(last, sample.episode)
        episode_base += last + 1
    if not observations:
        hint = f' ({empty_hint})' if empty_hint else ''
        raise BagError(f'{", ".join(map(str, paths))}: no samples: observation_fn returned '
                       f'None for all {seen} samples{hint}')
    obs_array = np.stack(observations)
    if projection is not None:
        index = np.asarray(list(projection), dtype=np.int64)
        if index.ndim != 1 or index.size == 0 or index.min() < -dim or index.max() >= dim:
            raise ValueError(f'projection: indices {list(projection)} out of range for '
                             f'{dim}-dim observations')
        obs_array = obs_array[:, index]
    command_array = np.stack(commands).astype(np.float32)
    if table is not None:
        actions = nearest_action(np.stack(commands), table)
    else:
        actions = command_array.copy()
    return Dataset(observations=np.ascontiguousarray(obs_array, dtype=np.float32),
                   actions=actions,
                   episode_ids=np.asarray(episodes, dtype=np.int64),
                   commands=command_array,
                   times=np.asarray(times, dtype=np.float64),
                   sources=tuple(str(p) for p in paths))


# ----------------------------------------------------------------------------- bag info


@dataclasses.dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag, as ``ros2 bag info`` lists it."""

    name: str
    msgtype: str
    count: int
    serialization_format: str
    offered_qos: Tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class BagInfo:
    """What ``ros2 bag info`` shows about a bag."""

    path: str
    storage: str
    files: Tuple[str, ...]
    size_bytes: int
    version: Optional[int]
    ros_distro: Optional[str]
    start_ns: int
    end_ns: int
    message_count: int
    topics: Tuple[TopicInfo, ...]

    @property
    def duration(self) -> float:
        """Seconds from the first to the last message."""
        return max(0.0, (self.end_ns - self.start_ns) * 1e-9) if self.message_count else 0.0


def _qos_summary(qos) -> str:
    return (f'{qos.reliability.name.lower()}/{qos.durability.name.lower()}/'
            f'{qos.history.name.lower()}({qos.depth})')


def bag_info(bag_path: PathLike) -> BagInfo:
    """Storage, duration, topics, types and counts of a bag (BagError when unreadable)."""
    path = Path(bag_path)
    reader = _open_reader(path, _jazzy_typestore())
    try:
        inner = reader.readers[0]
        if path.is_dir():
            files = tuple(str(path / p.name) for p in sorted(path.iterdir())
                          if p.suffix in ('.mcap', '.db3', '.zstd'))
            meta = yaml.safe_load((path / 'metadata.yaml').read_text())
            meta = (meta or {}).get('rosbag2_bagfile_information', {})
            storage = str(meta.get('storage_identifier', '?'))
            version = meta.get('version')
            distro = meta.get('ros_distro')
        else:
            files = (str(path),)
            storage = 'mcap' if path.suffix == '.mcap' else 'sqlite3'
            version = None
            distro = None
        topics = []
        for conn in sorted(reader.connections, key=lambda c: c.topic):
            ext = conn.ext
            topics.append(TopicInfo(
                name=conn.topic, msgtype=conn.msgtype, count=int(conn.msgcount),
                serialization_format=getattr(ext, 'serialization_format', 'cdr'),
                offered_qos=tuple(_qos_summary(q) for q in getattr(
                    ext, 'offered_qos_profiles', []))))
        count = int(inner.message_count)
        return BagInfo(path=str(path), storage=storage, files=files,
                       size_bytes=sum(Path(f).stat().st_size for f in files),
                       version=version, ros_distro=distro,
                       start_ns=int(inner.start_time) if count else 0,
                       end_ns=int(inner.end_time) - 1 if count else 0,
                       message_count=count, topics=tuple(topics))
    except BagError:
        raise
    except Exception as exc:  # noqa: B902 - mangled metadata fails in many ways: unreadable
        raise BagError(f'{path}: cannot read bag ({_one_line(exc)})') from None
    finally:
        _close_quietly(reader)


# ------------------------------------------------------------ guidance hook (logo train)


def detect_namespace(bag_paths: Union[PathLike, Iterable[PathLike]]) -> str:
    """Return the namespace of the demo topics when the bags hold no ``/odom`` but one ``NS/odom``.

    Bags recorded under a namespace (``logo record-demos``, a namespaced robot) name their
    topics ``/NS/odom``...; ``''`` when ``/odom`` is there or the choice is ambiguous.
    """
    names = {t.name for p in expand_bag_paths(bag_paths) for t in bag_info(p).topics}
    spaces = {n[:-len('/odom')] for n in names if n.endswith('/odom')}
    return spaces.pop() if '/odom' not in names and len(spaces) == 1 else ''


def is_bag_path(path: PathLike) -> bool:
    """Whether ``path`` is a bag (directory, .mcap, .db3) or a folder of bags."""
    path = Path(path)
    if path.is_file():
        return path.suffix in ('.mcap', '.db3')
    if not path.is_dir():
        return False
    if (path / 'metadata.yaml').exists() or any(path.glob('*.mcap')) or any(
            path.glob('*.db3')):
        return True
    return any(p.is_dir() and ((p / 'metadata.yaml').exists() or any(p.glob('*.mcap'))
                               or any(p.glob('*.db3'))) for p in path.iterdir())


def load_demonstrations(path: Union[PathLike, Iterable[PathLike]],
                        observation_fn: Callable[[AlignedSample], Optional[np.ndarray]],
                        action_table: Optional[Sequence[Sequence[float]]] = None,
                        projection: Optional[Sequence[int]] = None,
                        **kwargs) -> Tuple[np.ndarray, np.ndarray]:
    """``(observations (N, d), actions)`` of demonstration bags, for guidance sources.

    The hook ``logo_agent.core.demos.load_demonstrations`` calls for a rosbag2 path:
    ``observation_fn`` and ``action_table`` come from the task, ``projection`` from
    the guidance config; other keywords go to :func:`load_dataset`.
    """
    dataset = load_dataset(path, observation_fn, action_table, projection, **kwargs)
    return dataset.observations, dataset.actions
