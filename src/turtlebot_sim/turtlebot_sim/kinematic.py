"""The paper's low-fidelity kinematic simulator (LOGO, appendix F), vectorised over N robots."""
import math
from typing import Any, Optional, Union

import numpy as np

from turtlebot_sim.types import (
    as_poses, load_robot_config, RobotConfig, sanitize_commands, SimState, wrap_angle)
from turtlebot_sim.worlds import load_world, ObstacleField, place_world, World


class KinematicSim:
    """Unicycle kinematics of N TurtleBot3 Burgers, one Euler step per control period.

    Dynamics (the paper's equations, Delta = ``control_period``)::

        x[t+1]     = x[t] + v[t] cos(theta[t]) Delta
        y[t+1]     = y[t] + v[t] sin(theta[t]) Delta
        theta[t+1] = theta[t] + omega[t] Delta          (wrapped to [-pi, pi))

    Action space: ``commands`` (N, 2) float = (v [m/s], omega [rad/s]), clamped to
    |v| <= max_linear_velocity (0.22) and |omega| <= max_angular_velocity (2.84) of the robot
    config; a row with a NaN or inf stops that robot (the command becomes (0, 0)). There is no
    acceleration limit, inertia, slip or noise: this is the idealised model.

    Observation: a :class:`~turtlebot_sim.types.SimState` with ``pose`` (N, 3) x, y [m], yaw
    [rad] in the odom (= world) frame (REP-103), ``twist`` (N, 2) = the applied clamped
    command, ``collision`` (N,) bool = the footprint circle (radius ``footprint_radius``)
    overlaps an obstacle of ``world`` after the step (robots pass through obstacles; the flag
    only reports it), ``scan`` (N, 360) [m] analytic ray casts against the world's obstacles
    from the base_scan offset when ``lidar=True`` (inf beyond range_max, Gaussian noise of
    ``lidar_noise_std``), else None. ``time`` [s] since reset.

    Starting state: ``start_pose`` (default: the world's, (0, 0, pi/2): origin heading +y) for
    every robot, or the poses passed to ``reset``. The world's obstacles are placed relative to
    ``start_pose`` (:func:`turtlebot_sim.worlds.place_world`); ``reset(poses=...)`` moves
    only the robots.

    Args:
        num_robots: N, robots simulated side by side (they do not interact).
        control_period: Delta [s] per ``step``.
        robot: a robot name in config/robot/, a YAML path or a RobotConfig.
        world: None (no obstacles), a world name in config/worlds/, a path or a World.
        lidar: compute scans.
        lidar_noise_std: range noise [m] (0 = exact).
        start_pose: default reset pose (x, y, yaw); None = the world's start pose. The world's
            obstacles follow it.
        seed: seed of the noise generator (reset(seed=...) reseeds).
    """

    def __init__(self, num_robots: int = 1, control_period: float = 0.1,
                 robot: Union[str, RobotConfig] = 'burger',
                 world: Union[None, str, World] = None, lidar: bool = False,
                 lidar_noise_std: float = 0.0, start_pose: Optional[Any] = None,
                 seed: Optional[int] = None) -> None:
        if not isinstance(num_robots, int) or num_robots < 1:
            raise ValueError('num_robots must be a positive integer, got %r' % (num_robots,))
        if not (isinstance(control_period, (int, float)) and math.isfinite(control_period)
                and control_period > 0):
            raise ValueError('control_period must be a positive number of seconds, got %r'
                             % (control_period,))
        if lidar_noise_std < 0 or not math.isfinite(lidar_noise_std):
            raise ValueError('lidar_noise_std must be >= 0 m, got %r' % (lidar_noise_std,))
        self.num_robots = num_robots
        self.control_period = float(control_period)
        self.robot = robot if isinstance(robot, RobotConfig) else load_robot_config(robot)
        if world is None:
            world = World(name='none')
        elif not isinstance(world, World):
            world = load_world(world)
        self.start_pose = tuple(world.start_pose if start_pose is None else start_pose)
        self.world = place_world(world, self.start_pose)
        self.lidar = bool(lidar)
        self.lidar_noise_std = float(lidar_noise_std)
        self._limits = self.robot.command_limits
        self._rng = np.random.default_rng(seed)
        self._beam_angles = self.robot.lidar.angles
        self._prepare_obstacles()
        self._pose = as_poses(None, num_robots, self.start_pose)
        self._twist = np.zeros((num_robots, 2))
        self._time = 0.0

    def _prepare_obstacles(self) -> None:
        self._field = ObstacleField(self.world.obstacles)
        # The scan plane above the floor: obstacles no taller than it are not seen.
        self._scan_height = (self.robot.base_footprint_to_base_link_z
                             + self.robot.base_scan_offset[2])

    def reset(self, poses: Optional[np.ndarray] = None, seed: Optional[int] = None) -> SimState:
        """Place the robots at ``poses`` (N, 3) or the start pose, at rest, time 0."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._pose = as_poses(poses, self.num_robots, self.start_pose)
        self._pose[:, 2] = wrap_angle(self._pose[:, 2])
        self._twist = np.zeros((self.num_robots, 2))
        self._time = 0.0
        return self._state()

    def step(self, commands: np.ndarray) -> SimState:
        """Advance one control period with commands (N, 2) = (v [m/s], omega [rad/s])."""
        cmd, _ = sanitize_commands(commands, self.num_robots, self._limits)
        pose = self._pose
        dt = self.control_period
        theta = pose[:, 2]
        new = np.empty_like(pose)
        new[:, 0] = pose[:, 0] + cmd[:, 0] * np.cos(theta) * dt
        new[:, 1] = pose[:, 1] + cmd[:, 0] * np.sin(theta) * dt
        new[:, 2] = (theta + cmd[:, 1] * dt + math.pi) % (2.0 * math.pi) - math.pi
        self._pose = new
        self._twist = cmd
        self._time += dt
        return self._state()

    def close(self) -> None:
        """Nothing to release (kept for interface parity with BulletSim)."""

    def _state(self) -> SimState:
        return SimState(pose=self._pose.copy(), twist=self._twist.copy(),
                        scan=self._scan() if self.lidar else None,
                        collision=self._collision(), time=self._time)

    def _collision(self) -> np.ndarray:
        if self._field.empty:
            return np.zeros(self.num_robots, dtype=bool)
        return self._field.clearance(self._pose[:, :2]) < self.robot.footprint_radius

    def _scan(self) -> np.ndarray:
        """Analytic 2D ray casts (N, beams) from base_scan against cylinders and boxes."""
        lidar = self.robot.lidar
        ox, oy, _ = self.robot.base_scan_offset
        yaw = self._pose[:, 2]
        c, s = np.cos(yaw), np.sin(yaw)
        origin = np.stack([self._pose[:, 0] + c * ox - s * oy,
                           self._pose[:, 1] + s * ox + c * oy], axis=1)       # (N, 2)
        ang = yaw[:, None] + self._beam_angles[None]                          # (N, B)
        best = self._field.first_hits(origin, np.cos(ang), np.sin(ang),
                                      height=self._scan_height)
        if self.lidar_noise_std > 0:
            best = best + self._rng.normal(0.0, self.lidar_noise_std, best.shape)
        best = np.where(best < lidar.range_min, lidar.range_min, best)
        return np.where(best > lidar.range_max, np.inf, best)
