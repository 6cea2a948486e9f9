"""The paper's TurtleBot tasks (appendix F) as pure functions over poses and scans.

Waypoint tracking: the robot starts at the origin of a grid laid out on its base link, (0, 0, 0)
facing +x (Gazebo's spawn, and a real robot's odometry at power-on), and must reach a waypoint
(x_w, y_w) with x_w ~ U[-1, 1], y_w = 1 within ``goal_tolerance`` on both axes: 1 m to its
left, 45 to 135 degrees off its heading, up to 1 m behind it. ``start_pose`` sets the start
heading; (0, 0, pi/2) puts every waypoint within 45 degrees ahead, an easier exploration
problem (benchmarks/results/task_geometry.md measures both).

State (3 dims): s = ((x - x_w) / G, (y - y_w) / G, wrap(theta - theta_w)), theta_w the heading
of the ray from the robot to the waypoint. Obstacle avoidance appends the minimum lidar range of
each of six 60-degree sectors (9 dims): sector k centred k * 60 degrees CCW from straight
ahead, beams binned by their angle (:func:`logo_agent.tasks.geometry.sector_minima`); a sector
that saw nothing within range (0.0, NaN, +inf, out-of-range readings) reads
``lidar_range_max``.

Rewards, evaluated at the pose reached after an action (the paper's r_t):

=========================  ==========================================  ========
event                      dense                                       sparse
=========================  ==========================================  ========
collision (obstacle task)  ``collision_penalty`` (-1)                  -1
reached                    +10                                         +1
outside the boundary       -1                                          0
otherwise                  -0.166 d_t - 0.3184 |wrap(theta_w - theta)|  0
=========================  ==========================================  ========

with d_t = ((x - x_w)^2 + (y - y_w)^2) sin^2(theta_w - theta) + |x - x_w| + |y - y_w|.
The heading error is wrapped to [-pi, pi) before its absolute value is taken: odometry yaw
and atan2 both live on the circle, and an unwrapped difference would charge up to 2 pi for
a robot that points almost exactly at the waypoint.

Termination: reached, outside the boundary (|x| >= G or |y| >= G, in the start frame), or a
collision. Truncation: ``episode_seconds`` of control periods (20 s = 200 steps of 0.1 s).

The boundary G is not stated in the paper. We use G = 2 m: the waypoints lie within
sqrt(2) m of the start, so a 2 m box leaves the robot about a metre of room to overshoot or
loop around before the episode ends, and it keeps the normalised position in [-1.5, 1.5].
"""
import dataclasses
import math
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from demo_recorder import hindsight
from logo_agent.core.paths import config_dir
from logo_agent.tasks.geometry import (
    as_scan, heading_to, Scan, ScanError, sector_minima, track_error, wrap_angle,
)
import numpy as np
import yaml

#: The paper's dense reward constants (appendix F).
GOAL_REWARD_DENSE = 10.0
BOUNDARY_PENALTY_DENSE = -1.0
DISTANCE_WEIGHT = 0.166
HEADING_WEIGHT = 0.3184
#: TurtleBot3 Burger limits (ROBOTIS): every action must respect them.
BURGER_MAX_LINEAR = 0.22
BURGER_MAX_ANGULAR = 2.84

TASK_NAMES = ('waypoint', 'obstacle')


class TaskConfigError(ValueError):
    """A task config is malformed; the message names the key (and the file)."""


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """One robot task; fields mirror config/tasks/<name>.yaml."""

    #: Task name, 'waypoint' or 'obstacle'; checkpoints record it.
    name: str
    #: The discrete action table: rows of (v [m/s], omega [rad/s]).
    actions: Tuple[Tuple[float, float], ...]
    #: G [m]: the episode ends when |x| >= G or |y| >= G; also the position normaliser.
    boundary: float = 2.0
    #: Reached when |x - x_w| and |y - y_w| are both within this [m].
    goal_tolerance: float = 0.05
    #: Truncation after this much controlled time [s].
    episode_seconds: float = 20.0
    #: Seconds per action (Delta in the paper's kinematics).
    control_period: float = 0.1
    #: Nominal start (x, y, yaw) in the task frame; waypoints are drawn in that frame, so the
    #: yaw sets where they lie relative to the robot's heading (0: to its left, the paper's).
    start_pose: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: x_w ~ U[low, high] in the start frame [m].
    waypoint_x_range: Tuple[float, float] = (-1.0, 1.0)
    #: y_w in the start frame [m].
    waypoint_y: float = 1.0
    #: Number of lidar sector minima in the state (0: no lidar; 6 for obstacle avoidance).
    lidar_sectors: int = 0
    #: Ranges beyond this (and +inf) read as this value [m] (LDS-01: 3.5).
    lidar_range_max: float = 3.5
    #: Reward on a collision; the episode ends (obstacle task).
    collision_penalty: float = -1.0
    #: Backends without contact sensing call it a collision when a beam reads below this [m].
    collision_range: float = 0.15
    #: The simulator world for in-process backends ('empty', 'obstacle', or a path).
    world: str = 'empty'

    def __post_init__(self) -> None:
        if self.name not in TASK_NAMES:
            raise TaskConfigError(f'task.name: expected one of {TASK_NAMES}, got {self.name!r}')
        actions = np.asarray(self.actions, dtype=np.float64)
        if actions.ndim != 2 or actions.shape[1] != 2 or len(actions) < 2:
            raise TaskConfigError(
                f'task.actions: expected a list of at least 2 [v, omega] rows, got shape '
                f'{actions.shape}')
        if not np.all(np.isfinite(actions)):
            raise TaskConfigError('task.actions: every entry must be a finite number')
        if np.any(np.abs(actions[:, 0]) > BURGER_MAX_LINEAR + 1e-9) or np.any(
                np.abs(actions[:, 1]) > BURGER_MAX_ANGULAR + 1e-9):
            raise TaskConfigError(
                f'task.actions: |v| <= {BURGER_MAX_LINEAR} m/s and |omega| <= '
                f'{BURGER_MAX_ANGULAR} rad/s (TurtleBot3 Burger limits)')
        for key in ('boundary', 'goal_tolerance', 'episode_seconds', 'control_period',
                    'lidar_range_max', 'collision_range'):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise TaskConfigError(f'task.{key}: expected a positive number, got {value!r}')
        if len(self.start_pose) != 3:
            raise TaskConfigError('task.start_pose: expected [x, y, yaw]')
        low, high = self.waypoint_x_range
        if not low <= high:
            raise TaskConfigError('task.waypoint_x_range: expected [low, high] with low <= high')
        if max(abs(low), abs(high), abs(self.waypoint_y)) >= self.boundary:
            raise TaskConfigError('task.boundary: waypoints must lie inside the boundary')
        if self.lidar_sectors < 0 or (self.lidar_sectors and 360 % self.lidar_sectors):
            raise TaskConfigError('task.lidar_sectors: expected 0 or a divisor of 360')
        if self.name == 'obstacle' and self.lidar_sectors == 0:
            raise TaskConfigError('task.lidar_sectors: the obstacle task needs lidar sectors')

    @property
    def max_steps(self) -> int:
        """Control steps before truncation."""
        return int(round(self.episode_seconds / self.control_period))

    @property
    def uses_lidar(self) -> bool:
        return self.lidar_sectors > 0

    @property
    def observation_dim(self) -> int:
        return 3 + self.lidar_sectors

    @property
    def observation_names(self) -> List[str]:
        names = ['dx_over_G', 'dy_over_G', 'heading_error']
        return names + [f'lidar_sector_min_{k}' for k in range(self.lidar_sectors)]

    @property
    def action_table(self) -> np.ndarray:
        """The (n, 2) action table (v, omega) as float64."""
        return np.asarray(self.actions, dtype=np.float64)

    @property
    def frame(self) -> Dict[str, Any]:
        """The task geometry a policy is trained in (checkpoints record it as ``task_frame``)."""
        return {'start_pose': [float(v) for v in self.start_pose],
                'waypoint_x_range': [float(v) for v in self.waypoint_x_range],
                'waypoint_y': float(self.waypoint_y)}

    @property
    def waypoint_cone(self) -> Tuple[float, float]:
        """(centre, half-width) [rad] of the waypoints' bearings from the start, off its heading.

        The bearing of (x_w, y_w) seen from ``start_pose``, relative to the start heading, over
        x_w in ``waypoint_x_range``: (pi/2, pi/4) for the paper's geometry (45 to 135 degrees to
        the left), (0, pi/4) with the start facing +y.
        """
        return hindsight.waypoint_cone(self.start_pose, self.waypoint_x_range, self.waypoint_y)


@dataclasses.dataclass(frozen=True)
class StepOutcome:
    """What the task makes of the pose after an action."""

    reached: bool
    out_of_bounds: bool
    collided: bool
    timed_out: bool
    dense_reward: float
    sparse_reward: float
    distance: float
    heading_error: float

    @property
    def terminated(self) -> bool:
        return self.reached or self.out_of_bounds or self.collided

    @property
    def truncated(self) -> bool:
        return self.timed_out and not self.terminated


def relative_state(pose: Sequence[float], waypoint: Sequence[float],
                   boundary: float) -> np.ndarray:
    """Return the paper's 3-dim state ((x - x_w)/G, (y - y_w)/G, wrap(theta - theta_w))."""
    x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
    x_w, y_w = float(waypoint[0]), float(waypoint[1])
    theta_w = heading_to(x, y, x_w, y_w)
    return np.array([(x - x_w) / boundary, (y - y_w) / boundary,
                     float(wrap_angle(theta - theta_w))], dtype=np.float32)


def dense_reward(pose: Sequence[float], waypoint: Sequence[float], boundary: float,
                 goal_tolerance: float) -> float:
    """Return the paper's dense reward r_t (appendix F), without the collision case."""
    x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
    dx, dy = x - float(waypoint[0]), y - float(waypoint[1])
    if abs(dx) <= goal_tolerance and abs(dy) <= goal_tolerance:
        return GOAL_REWARD_DENSE
    if abs(x) >= boundary or abs(y) >= boundary:
        return BOUNDARY_PENALTY_DENSE
    heading_error = float(wrap_angle(heading_to(x, y, waypoint[0], waypoint[1]) - theta))
    return -DISTANCE_WEIGHT * track_error(dx, dy, heading_error) - HEADING_WEIGHT * abs(
        heading_error)


class RobotTask:
    """A task: observation, rewards, termination; no simulator, no ROS.

    Poses given to :meth:`evaluate` are in the task frame: the frame of the nominal start pose,
    so the boundary box is centred on the start. Backends that reset elsewhere convert with
    :meth:`to_task_frame`.
    """

    def __init__(self, config: TaskConfig) -> None:
        self.config = config

    # -- episode set-up -----------------------------------------------------------------
    def sample_waypoint(self, rng: np.random.Generator) -> np.ndarray:
        """Draw (x_w, y_w) in the task frame: x_w ~ U[low, high], y_w fixed."""
        low, high = self.config.waypoint_x_range
        return np.array([rng.uniform(low, high), self.config.waypoint_y])

    def anchor(self, start: Sequence[float], goal: Sequence[float]) -> np.ndarray:
        """Return the pose whose task frame a goal is tracked in, from a robot at ``start``.

        The task frame puts ``start`` at the nominal start pose, so a trained policy sees the
        states it learned on. When the goal's bearing lies inside the waypoint cone
        (:attr:`TaskConfig.waypoint_cone`) the anchor is ``start`` itself; otherwise it keeps
        the start position but turns its heading so the goal lies at the cone's centre, and
        the turn the robot still has to make shows in the heading error. The policy node and
        the hindsight segments of drive bags both use this rule.
        """
        return hindsight.cone_anchor(start, goal, self.config.waypoint_cone)

    def to_task_frame(self, pose: Sequence[float], start_pose: Sequence[float]) -> np.ndarray:
        """Express an odom-frame pose in the task frame anchored at the episode's start pose."""
        nominal = self.config.start_pose
        x0, y0, yaw0 = (float(v) for v in start_pose)
        rot = nominal[2] - yaw0
        c, s = math.cos(rot), math.sin(rot)
        dx, dy = float(pose[0]) - x0, float(pose[1]) - y0
        return np.array([nominal[0] + c * dx - s * dy, nominal[1] + s * dx + c * dy,
                         float(wrap_angle(float(pose[2]) + rot))])

    # -- observation --------------------------------------------------------------------
    def lidar_features(self, scan: Any) -> np.ndarray:
        """Sector minima of a scan (a :class:`Scan`, or a bare array in the ideal layout).

        Raises ScanError when the scan is unusable as a whole.
        """
        return sector_minima(scan, self.config.lidar_sectors, self.config.lidar_range_max)

    def observe(self, pose: Sequence[float], waypoint: Sequence[float],
                scan: Optional[Any] = None) -> np.ndarray:
        """Return the observation (float32) of a pose, a waypoint and (obstacle task) a scan.

        ``scan``: a :class:`Scan` (a LaserScan's ranges and geometry), or a bare array of
        ranges with beam i at i * 360 / len degrees (the in-process simulators).
        """
        state = relative_state(pose, waypoint, self.config.boundary)
        if not self.config.uses_lidar:
            return state
        if scan is None:
            raise ValueError(f'task {self.config.name!r} needs a lidar scan, got None '
                             '(is the lidar on and the scan topic connected?)')
        return np.concatenate([state, self.lidar_features(scan).astype(np.float32)])

    def observation_from_sim_state(self, state: Any, waypoint: Sequence[float],
                                   index: int = 0) -> np.ndarray:
        """Observation of robot ``index`` in a turtlebot_sim SimState."""
        scan = None if state.scan is None else state.scan[index]
        return self.observe(state.pose[index], waypoint, scan)

    def observation_from_sample(self, sample: Any) -> Optional[np.ndarray]:
        """Observation for a demo_recorder AlignedSample, or None when it cannot be formed.

        The sample's goal (x, y, yaw) is the waypoint, its odom pose the robot pose, both in
        the odom frame. Samples without a goal, without a needed scan, or with non-finite
        values are skipped (None), so a bag becomes a dataset of valid pairs.
        The scan is read by the geometry the sample carries (``scan_geometry``: angle_min,
        angle_increment, range_min, range_max of the recorded LaserScan); a sample without
        it is read in the ideal full-circle layout. A scan unusable as a whole skips the
        sample too.
        """
        if sample.goal is None or sample.pose is None:
            return None
        scan = getattr(sample, 'scan', None)
        if self.config.uses_lidar and scan is None:
            return None
        geometry = getattr(sample, 'scan_geometry', None)
        if scan is not None and geometry is not None:
            angle_min, increment, range_min, range_max = (float(v) for v in geometry)
            scan = Scan(np.asarray(scan, dtype=np.float64), angle_min, increment, range_min,
                        range_max)
        try:
            obs = self.observe(sample.pose, sample.goal[:2], scan)
        except ScanError:  # a scan unusable as a whole
            return None
        return obs if np.all(np.isfinite(obs)) else None

    # -- reward and termination ---------------------------------------------------------
    def collision_from_scan(self, scan: Optional[Any]) -> bool:
        """Collision proxy for backends without contact sensing: a return closer than the limit.

        Only beams that saw something count (:meth:`Scan.returns`): -inf (REP-117 'too
        close') does; 0.0 (LDS-01's 'no return'), NaN, +inf and out-of-range readings do not.
        """
        if scan is None:
            return False
        data = as_scan(scan)
        hit = data.returns()
        return bool(np.any(data.distances(math.inf)[hit] < self.config.collision_range))

    def evaluate(self, pose: Sequence[float], waypoint: Sequence[float], steps: int,
                 collided: bool = False) -> StepOutcome:
        """Judge the task-frame pose reached after ``steps`` actions of the episode."""
        cfg = self.config
        x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
        dx, dy = x - float(waypoint[0]), y - float(waypoint[1])
        reached = abs(dx) <= cfg.goal_tolerance and abs(dy) <= cfg.goal_tolerance
        out = abs(x) >= cfg.boundary or abs(y) >= cfg.boundary
        collided = bool(collided) and cfg.name == 'obstacle'
        heading_error = float(wrap_angle(heading_to(x, y, waypoint[0], waypoint[1]) - theta))
        if collided:
            dense, sparse = cfg.collision_penalty, cfg.collision_penalty
        else:
            dense = dense_reward(pose, waypoint, cfg.boundary, cfg.goal_tolerance)
            sparse = 1.0 if reached else 0.0
        return StepOutcome(
            reached=bool(reached and not collided), out_of_bounds=bool(out and not reached),
            collided=collided, timed_out=steps >= cfg.max_steps, dense_reward=float(dense),
            sparse_reward=float(sparse), distance=math.hypot(dx, dy),
            heading_error=heading_error)


# -- config files ---------------------------------------------------------------------------
def _task_from_mapping(data: Mapping[str, Any], where: str) -> TaskConfig:
    fields = {f.name for f in dataclasses.fields(TaskConfig)}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise TaskConfigError(f'{where}: unknown key task.{unknown[0]} (known: {sorted(fields)})')
    kwargs: Dict[str, Any] = dict(data)
    for key in ('start_pose', 'waypoint_x_range'):
        if key in kwargs:
            kwargs[key] = tuple(float(v) for v in kwargs[key])
    if 'actions' in kwargs:
        try:
            kwargs['actions'] = tuple((float(v), float(w)) for v, w in kwargs['actions'])
        except (TypeError, ValueError):
            raise TaskConfigError(f'{where}: task.actions: expected a list of [v, omega] rows')
    try:
        return TaskConfig(**kwargs)
    except TaskConfigError as err:
        raise TaskConfigError(f'{where}: {err}') from None
    except TypeError as err:
        raise TaskConfigError(f'{where}: {err}') from None


def load_task_config(name_or_path: str, overrides: Optional[Mapping[str, Any]] = None
                     ) -> TaskConfig:
    """Load config/tasks/<name>.yaml (or a YAML path) into a TaskConfig, with overrides."""
    path = Path(name_or_path)
    if path.suffix not in ('.yaml', '.yml'):
        path = config_dir() / 'tasks' / f'{name_or_path}.yaml'
    if not path.is_file():
        raise TaskConfigError(f'task config {str(path)!r} not found (tasks: {TASK_NAMES} or a '
                              'path to a YAML file)')
    with open(path, encoding='utf-8') as stream:
        try:
            data = yaml.safe_load(stream)
        except yaml.YAMLError as err:
            raise TaskConfigError(f'{path}: not valid YAML ({err})'.splitlines()[0]) from None
    if not isinstance(data, dict) or not isinstance(data.get('task'), dict):
        raise TaskConfigError(f'{path}: expected a mapping with a "task:" section')
    merged = dict(data['task'])
    merged.update(overrides or {})
    return _task_from_mapping(merged, str(path))


def load_task(name_or_path: str, overrides: Optional[Mapping[str, Any]] = None) -> RobotTask:
    """Shorthand: RobotTask(load_task_config(...))."""
    return RobotTask(load_task_config(name_or_path, overrides))
