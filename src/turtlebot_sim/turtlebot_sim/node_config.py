"""Configuration of the sim node and its command checks (pure: no rclpy).

The node reads these fields as ROS parameters of node ``turtlebot_sim`` (config/sim.yaml in
``turtlebot_sim: ros__parameters:`` form); this module validates them and decides what to do
with each received cmd_vel, so both are unit-testable without a ROS graph.
"""
import dataclasses
import math
from typing import Optional, Sequence, Tuple

import numpy as np

from turtlebot_sim.lidar_models import LIDAR_MODELS
from turtlebot_sim.types import ConfigError

MODES = ('realtime', 'lockstep')
#: Where odom comes from: the simulated pose, or the wheel joints as gz's DiffDrive does.
ODOM_SOURCES = ('ground_truth', 'wheels')


@dataclasses.dataclass(frozen=True)
class SimNodeConfig:
    """Parameters of ``ros2 run turtlebot_sim sim`` (node name ``turtlebot_sim``).

    The defaults make the node a drop-in for ROBOTIS's Jazzy turtlebot3_gazebo + ros_gz_bridge
    with the Burger: TwistStamped cmd_vel, the robot at (0, 0, 0) facing +x, the last command
    held until the next one (no timeout, like turtlebot3_node and OpenCR), odom at 30 Hz and
    scan at 5 Hz.
    """

    #: 'realtime' (wall-clock paced, like Gazebo) or 'lockstep' (one control period per cmd_vel).
    mode: str = 'realtime'
    #: Simulated seconds per received cmd_vel in lockstep mode.
    control_period: float = 0.1
    #: World name in config/worlds/ or a YAML path.
    world: str = 'empty'
    #: Robot name in config/robot/ or a YAML path.
    robot: str = 'burger'
    #: Subscribe geometry_msgs/TwistStamped (Jazzy TurtleBot3 bringup, Gazebo bridge); false:
    #: plain geometry_msgs/Twist.
    cmd_vel_stamped: bool = True
    #: realtime: stop the robot when the last command is older than this [s]; 0 holds the last
    #: command until the next one, as the real robot does.
    cmd_timeout: float = 0.0
    #: Simulate the lidar and publish scan.
    lidar: bool = True
    #: Whose LaserScan conventions scan follows: 'ideal' (+inf beyond range), 'gazebo'
    #: (turtlebot3_gazebo: 360 beams 6.28 / 359 rad apart, +inf beyond range), 'lds01'
    #: (hls_lfcd_lds_driver: 0.0 for no return), 'lds02' (ld08_driver: NaN bins, a beam
    #: count that changes from scan to scan) or 'lds03' (coin_d4_driver: N - 1 beams over
    #: 2 pi / N, NaN for no return).
    lidar_model: str = 'ideal'
    #: 'ground_truth' (odom is the simulated pose) or 'wheels' (integrated from the wheel
    #: joints, as Jazzy's gz diff-drive does: it drifts when the wheels slip).
    odom_source: str = 'ground_truth'

    #: Lidar range noise standard deviation [m].
    lidar_noise_std: float = 0.01
    #: Seed of the lidar noise and of randomised start poses.
    seed: int = 0
    #: Start pose (x [m], y [m], yaw [rad]), like Gazebo's empty world and a real robot's odom;
    #: empty = the world's own start pose. The world's obstacles keep their place relative to
    #: the start (a world describes them relative to its own start pose).
    start_pose: Tuple[float, ...] = (0.0, 0.0, 0.0)
    #: Draw the start pose uniformly within +-start_randomization around start_pose on reset.
    randomize_start: bool = False
    #: Half-widths (dx [m], dy [m], dyaw [rad]) of the randomised start.
    start_randomization: Tuple[float, float, float] = (0.1, 0.1, 0.3)
    #: realtime: odom rate [Hz] (= the physics control rate in realtime mode).
    odom_rate: float = 30.0
    #: realtime: scan rate [Hz] (LDS-01: 5 Hz).
    scan_rate: float = 5.0
    #: Publish sim time on /clock (one sim per ROS domain should own it).
    publish_clock: bool = True
    #: Publish /tf (odom -> base_footprint) and /tf_static (the URDF's fixed joints); needs
    #: tf2_msgs (apt ROS), otherwise one log line says TF is off.
    publish_tf: bool = True
    #: Every this many seconds, look for cmd_vel publishers of the wrong type or QoS [s].
    cmd_vel_check_period: float = 2.0
    #: lockstep: with no command for this long [s, wall], republish the last odom/scan/clock
    #: (same stamps) so a client that missed them (best-effort QoS) still gets the state.
    idle_republish_period: float = 1.0
    #: Reject commands with |v| or |omega| above this multiple of the Burger limits (the
    #: robot stops); commands between the limit and this are clamped.
    reject_factor: float = 10.0
    #: PyBullet physics step [s] and solver iterations.
    physics_timestep: float = 1.0 / 60.0
    solver_iterations: int = 50
    #: PyBullet constraint solver: 'dantzig' (MLCP) or 'pgs'.
    solver: str = 'dantzig'
    #: Frame ids (prefix them in multi-robot setups that share one TF tree).
    odom_frame: str = 'odom'
    base_frame: str = 'base_footprint'
    scan_frame: str = 'base_scan'

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError('mode must be one of %s, got %r' % (', '.join(MODES), self.mode))
        for key in ('control_period', 'odom_rate', 'scan_rate', 'idle_republish_period',
                    'reject_factor', 'physics_timestep', 'cmd_vel_check_period'):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0:
                raise ConfigError('%s must be a positive number, got %r' % (key, value))
        if isinstance(self.cmd_timeout, bool) or not isinstance(self.cmd_timeout, (int, float)) \
                or not math.isfinite(self.cmd_timeout) or self.cmd_timeout < 0:
            raise ConfigError('cmd_timeout must be a number of seconds >= 0 (0: hold the last '
                              'command), got %r' % (self.cmd_timeout,))
        if self.lidar_model not in LIDAR_MODELS:
            raise ConfigError('lidar_model must be one of %s, got %r'
                              % (', '.join(LIDAR_MODELS), self.lidar_model))
        if self.odom_source not in ODOM_SOURCES:
            raise ConfigError('odom_source must be one of %s, got %r'
                              % (', '.join(ODOM_SOURCES), self.odom_source))
        if self.reject_factor < 1:
            raise ConfigError('reject_factor must be >= 1, got %r' % (self.reject_factor,))
        if not (math.isfinite(self.lidar_noise_std) and self.lidar_noise_std >= 0):
            raise ConfigError('lidar_noise_std must be >= 0, got %r' % (self.lidar_noise_std,))
        if not isinstance(self.solver_iterations, int) or self.solver_iterations < 1:
            raise ConfigError('solver_iterations must be a positive integer, got %r'
                              % (self.solver_iterations,))
        start = tuple(float(v) for v in self.start_pose)
        if len(start) not in (0, 3) or not all(math.isfinite(v) for v in start):
            raise ConfigError('start_pose must be [] or [x, y, yaw], got %r'
                              % (list(self.start_pose),))
        object.__setattr__(self, 'start_pose', start)
        spread = tuple(float(v) for v in self.start_randomization)
        if len(spread) != 3 or not all(math.isfinite(v) and v >= 0 for v in spread):
            raise ConfigError('start_randomization must be [dx, dy, dyaw] >= 0, got %r'
                              % (list(self.start_randomization),))
        object.__setattr__(self, 'start_randomization', spread)
        if self.solver not in ('dantzig', 'pgs'):
            raise ConfigError('solver must be dantzig or pgs, got %r' % (self.solver,))
        for key in ('world', 'robot', 'odom_frame', 'base_frame', 'scan_frame'):
            if not isinstance(getattr(self, key), str) or not getattr(self, key):
                raise ConfigError('%s must be a non-empty string' % key)

    @property
    def realtime_period(self) -> float:
        """Physics control period in realtime mode [s]: one step per odom message."""
        return 1.0 / self.odom_rate


def check_command(linear: Sequence[float], angular: Sequence[float], limits: np.ndarray,
                  reject_factor: float) -> Tuple[np.ndarray, Optional[str]]:
    """Decide what a cmd_vel does: (command (2,) to apply, reason it was rejected or None).

    Only linear.x and angular.z drive a differential-drive robot; the other components are
    ignored (as Gazebo's diff-drive plugin does), unless they are NaN/inf. A command with any
    non-finite component, or |v| / |omega| above ``reject_factor`` times the limits, is
    rejected: the robot stops. Otherwise v and omega are clamped to the limits.
    """
    names = ('linear.x', 'linear.y', 'linear.z', 'angular.x', 'angular.y', 'angular.z')
    values = tuple(linear) + tuple(angular)
    for name, value in zip(names, values):
        if not math.isfinite(value):
            return np.zeros(2), '%s is %r (not finite)' % (name, value)
    v, omega = float(linear[0]), float(angular[2])
    if abs(v) > reject_factor * limits[0]:
        return np.zeros(2), ('linear.x = %g m/s is absurd (more than %g x the %g m/s limit)'
                             % (v, reject_factor, limits[0]))
    if abs(omega) > reject_factor * limits[1]:
        return np.zeros(2), ('angular.z = %g rad/s is absurd (more than %g x the %g rad/s '
                             'limit)' % (omega, reject_factor, limits[1]))
    return np.clip(np.array([v, omega]), -limits, limits), None


def draw_start_pose(start: Sequence[float], spread: Sequence[float],
                    rng: Optional[np.random.Generator]) -> np.ndarray:
    """Return the reset pose: ``start`` or, with an rng, start + U(-spread, spread)."""
    pose = np.asarray(start, dtype=np.float64).copy()
    if rng is not None:
        spread_arr = np.asarray(spread, dtype=np.float64)
        pose = pose + rng.uniform(-spread_arr, spread_arr)
        pose[2] = (pose[2] + math.pi) % (2.0 * math.pi) - math.pi
    return pose
