"""The policy node's decision logic, free of ROS: sensors and goals in, a safe command out.

The controller keeps the latest odom pose and scan with their arrival times, a list of
waypoints it tracks in order, and a policy. Each control tick it either drives (the policy's
command, clamped to the robot's limits) or stops with a reason:

- ``no policy``, ``no goal``, ``goal reached`` (the last waypoint is done);
- ``odom stale`` / ``scan stale``: no new message for ``sensor_timeout`` seconds. A message
  that repeats the previous one's header stamp brings no new data and does not count (a
  bridge or driver re-publishing its last value); a zero stamp (an unstamped publisher) and
  a stamp that moves backwards (a simulator reset) do;
- ``odom invalid`` / ``scan invalid``: NaN or inf in the pose, or a scan unusable as a whole
  (bad geometry, or a lidar sector with fewer than
  :data:`~logo_agent.tasks.geometry.MIN_BEAMS_PER_SECTOR` beams). The obstacle task needs the
  scan; the waypoint task uses one for the front stop below once one has arrived (from then
  on a stale scan stops it too: the stop must not switch itself off silently);
- ``goal timeout``: the current waypoint was not reached within ``goal_timeout`` seconds of
  starting to track it (an unreachable goal); it stays stopped until new goals arrive.

Front stop (both tasks, for robots that hold their last command): while a scan return within
``stop_half_angle`` degrees of straight ahead is closer than ``stop_distance`` [m, from the
lidar], forward motion is refused (v > 0 becomes 0, rotation and reversing stay allowed) and
the reason is ``obstacle ahead``; a command left with no rotation is a stop (one zero, not a
stream that would fight teleop). ``stop_distance`` 0 turns it off.

Waypoints are odom-frame positions and may be reached from any start pose and heading.

Each waypoint is tracked in a task frame anchored where tracking it began, as in training
(the env anchors the task frame at the episode's start pose), so a trained policy sees the
states it learned on (:meth:`logo_agent.tasks.RobotTask.anchor`): the robot's pose when the
waypoint lies within the task's waypoint cone (the paper's geometry: 45 to 135 degrees to
the left of the heading); otherwise the robot's position with a heading that puts the
waypoint at the cone's centre, the turn still to make showing in the heading error. A
waypoint counts as reached with the task's per-axis tolerance, in that frame.
"""
import dataclasses
import math
from typing import Any, List, Optional, Sequence, Tuple

from logo_agent.tasks import as_scan, nearest_ahead, RobotTask, Scan, ScanError
import numpy as np

#: How a discrete policy's action is chosen each tick.
ACTION_SELECTIONS = ('argmax', 'sample')


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    """Safety and tracking settings of the policy node (ROS parameters of the same name)."""

    #: Seconds after which odom (and, for the obstacle task, scan) counts as stale.
    sensor_timeout: float = 0.5
    #: Clamp of |v| [m/s] (TurtleBot3 Burger: 0.22).
    max_linear: float = 0.22
    #: Clamp of |omega| [rad/s] (TurtleBot3 Burger: 2.84).
    max_angular: float = 2.84
    #: Per-axis tolerance [m] to call a waypoint reached; <= 0 uses the task's (0.05).
    goal_tolerance: float = 0.0
    #: 'argmax' (deterministic), 'sample' (draw from the policy, as during training), or
    #: 'auto': what the policy's ``meta['action_selection']`` says (stamped when it was
    #: shipped, from evaluating both), else 'argmax'.
    action_selection: str = 'auto'
    #: Seed of the sampling generator.
    seed: int = 0
    #: Seconds [node clock] to reach a waypoint before stopping ('goal timeout'); 0 = no limit.
    goal_timeout: float = 0.0
    #: Refuse forward motion while a return ahead is closer than this [m, from the lidar];
    #: 0 = off. Burger: the body's front edge is 0.137 m ahead of the lidar (radius 0.105 m
    #: around base_link, lidar 0.032 m behind it); a scan is up to 0.2 s old at 5 Hz, in
    #: which 0.21 m/s covers 0.04 m: 0.18 m.
    stop_distance: float = 0.18
    #: Half-angle [deg] of the cone ahead that the front stop watches.
    stop_half_angle: float = 30.0

    def __post_init__(self) -> None:
        if self.action_selection not in ACTION_SELECTIONS + ('auto',):
            raise ValueError(f"action_selection: expected 'auto', 'argmax' or 'sample', got "
                             f'{self.action_selection!r}')
        for key in ('sensor_timeout', 'max_linear', 'max_angular'):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'{key}: expected a positive number, got {value!r}')
        if not (math.isfinite(self.goal_timeout) and self.goal_timeout >= 0):
            raise ValueError(f'goal_timeout: expected seconds >= 0, got {self.goal_timeout!r}')
        if not (math.isfinite(self.stop_distance) and self.stop_distance >= 0):
            raise ValueError(f'stop_distance: expected metres >= 0 (0 = off), got '
                             f'{self.stop_distance!r}')
        if not (math.isfinite(self.stop_half_angle) and 0 < self.stop_half_angle <= 180):
            raise ValueError(f'stop_half_angle: expected degrees in (0, 180], got '
                             f'{self.stop_half_angle!r}')


def resolve_action_selection(requested: str, policy: Optional[Any]) -> str:
    """Return 'argmax' or 'sample': ``requested``, or for 'auto' the policy's stamp."""
    if requested != 'auto':
        return requested
    stamp = (getattr(policy, 'meta', None) or {}).get('action_selection')
    return stamp if stamp in ACTION_SELECTIONS else 'argmax'


@dataclasses.dataclass(frozen=True)
class Decision:
    """One control tick's outcome."""

    command: Tuple[float, float]
    driving: bool
    reason: str
    goal_index: int
    goal: Optional[Tuple[float, float]]


def _repeats(stamp: Optional[int], previous: Optional[int]) -> bool:
    """Whether a message re-sends the previous one (same non-zero header stamp)."""
    return stamp is not None and stamp != 0 and stamp == previous


def parse_waypoints(flat: Sequence[float]) -> List[Tuple[float, float]]:
    """Turn the ``waypoints`` parameter [x1, y1, x2, y2, ...] into pairs (odom frame)."""
    values = [float(v) for v in flat]
    if len(values) % 2:
        raise ValueError(f'waypoints: expected pairs [x1, y1, x2, y2, ...], got {len(values)} '
                         'numbers')
    if not all(math.isfinite(v) for v in values):
        raise ValueError('waypoints: every coordinate must be finite')
    return list(zip(values[0::2], values[1::2]))


class PolicyController:
    """Waypoint tracking with a policy and a stop-on-doubt safety layer."""

    def __init__(self, task: RobotTask, config: ControllerConfig,
                 policy: Optional[Any] = None) -> None:
        self.task = task
        self.config = config
        self.policy = policy
        self.tolerance = (config.goal_tolerance if config.goal_tolerance > 0
                          else task.config.goal_tolerance)
        self._rng = np.random.default_rng(config.seed)
        self.goals: List[Tuple[float, float]] = []
        self.goal_index = 0
        self._anchor: Optional[np.ndarray] = None
        self._goal_since = -math.inf
        self._pose: Optional[np.ndarray] = None
        self._pose_time = -math.inf
        self._pose_stamp: Optional[int] = None
        self._scan: Optional[Scan] = None
        self._scan_time = -math.inf
        self._scan_stamp: Optional[int] = None

    @property
    def action_selection(self) -> str:
        """'argmax' or 'sample': how the current policy's actions are chosen."""
        return resolve_action_selection(self.config.action_selection, self.policy)

    # -- inputs -------------------------------------------------------------------------
    def set_goals(self, goals: Sequence[Tuple[float, float]]) -> None:
        """Replace the waypoint list (odom frame); tracking restarts at the first."""
        self.goals = [(float(x), float(y)) for x, y in goals]
        self.goal_index = 0
        self._anchor = None

    def on_odom(self, pose: Sequence[float], now: float, stamp: Optional[int] = None) -> None:
        """Take an odom pose that arrived at ``now``; ``stamp``: its header stamp [ns]."""
        if _repeats(stamp, self._pose_stamp):
            return
        self._pose = np.asarray(pose, dtype=np.float64)
        self._pose_time = now
        self._pose_stamp = stamp

    def on_scan(self, scan: Any, now: float, stamp: Optional[int] = None) -> None:
        """Take a scan that arrived at ``now``; ``stamp``: its header stamp [ns].

        ``scan``: a :class:`~logo_agent.tasks.geometry.Scan` (ranges with their LaserScan
        geometry) or a bare array of ranges in the ideal layout (beam i at i * 360 / len deg).
        """
        if _repeats(stamp, self._scan_stamp):
            return
        self._scan = as_scan(scan)
        self._scan_time = now
        self._scan_stamp = stamp

    @property
    def current_goal(self) -> Optional[Tuple[float, float]]:
        return self.goals[self.goal_index] if self.goal_index < len(self.goals) else None

    # -- decision -----------------------------------------------------------------------
    def _stop(self, reason: str) -> Decision:
        return Decision((0.0, 0.0), False, reason, self.goal_index, self.current_goal)

    def _reached(self, pose: np.ndarray, goal: Tuple[float, float]) -> bool:
        local = self.task.to_task_frame(pose, self._anchor)
        target = self._goal_in_task_frame(goal)
        return (abs(local[0] - target[0]) <= self.tolerance
                and abs(local[1] - target[1]) <= self.tolerance)

    def _goal_in_task_frame(self, goal: Tuple[float, float]) -> np.ndarray:
        return self.task.to_task_frame((goal[0], goal[1], 0.0), self._anchor)[:2]

    def needs_scan(self) -> bool:
        """Return whether a fresh scan is required.

        Always for the obstacle task; for the front stop once a scan has arrived.
        """
        return self.task.config.uses_lidar or (
            self.config.stop_distance > 0 and self._scan is not None)

    def decide(self, now: float) -> Decision:
        """Return the command for this tick (zero, with a reason, whenever in doubt)."""
        needs_scan = self.needs_scan()
        if self.policy is None:
            return self._stop('no policy')
        if self.goals and self.current_goal is None:
            # Done: the robot stays stopped whatever the sensors do (a lockstep sim, or a
            # driver that idles, stops publishing), so the reason stays what happened last.
            return self._stop('goal reached')
        if self._pose is None or now - self._pose_time > self.config.sensor_timeout:
            return self._stop('odom stale')
        if not np.all(np.isfinite(self._pose)):
            return self._stop('odom invalid')
        if needs_scan and (self._scan is None
                           or now - self._scan_time > self.config.sensor_timeout):
            return self._stop('scan stale')
        if not self.goals:
            return self._stop('no goal')
        while self.current_goal is not None:
            if self._anchor is None:
                self._anchor = self.task.anchor(self._pose, self.current_goal)
                self._goal_since = now
            if not self._reached(self._pose, self.current_goal):
                break
            self.goal_index += 1
            self._anchor = None
        goal = self.current_goal
        if goal is None:
            return self._stop('goal reached')
        if self.config.goal_timeout > 0 and now - self._goal_since > self.config.goal_timeout:
            return self._stop('goal timeout')
        local = self.task.to_task_frame(self._pose, self._anchor)
        scan = self._scan if self.task.config.uses_lidar else None
        ahead = math.inf
        try:
            obs = self.task.observe(local, self._goal_in_task_frame(goal), scan)
            if needs_scan and self.config.stop_distance > 0:
                ahead = nearest_ahead(self._scan, math.radians(self.config.stop_half_angle))
        except ScanError:
            return self._stop('scan invalid')
        if not np.all(np.isfinite(obs)):
            return self._stop('odom invalid')
        raw = (self.policy.command(obs, rng=self._rng) if self.action_selection == 'sample'
               else self.policy.command(obs))
        command = np.asarray(raw, dtype=np.float64).reshape(2)
        if not np.all(np.isfinite(command)):
            return self._stop('policy output invalid')
        v = float(np.clip(command[0], -self.config.max_linear, self.config.max_linear))
        w = float(np.clip(command[1], -self.config.max_angular, self.config.max_angular))
        if v > 0 and ahead < self.config.stop_distance:
            if w == 0.0:  # nothing left of the command: a stop (one zero, no stream)
                return self._stop('obstacle ahead')
            return Decision((0.0, w), True, 'obstacle ahead', self.goal_index, goal)
        return Decision((v, w), True, 'tracking', self.goal_index, goal)
