# noqa: A005  (the module name turtlebot_sim.types is part of the interface)
"""Shared types of the simulators: the state they return, the robot facts, command checks.

Pure module (numpy and PyYAML only): imported by both simulators, the sim node and by
logo_agent's environments.
"""
import dataclasses
import math
import os
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np
import yaml

#: Default start pose (x [m], y [m], yaw [rad]): the origin, heading +y.
DEFAULT_START_POSE: Tuple[float, float, float] = (0.0, 0.0, math.pi / 2.0)


class ConfigError(ValueError):
    """A configuration value or file is wrong; the message names the key (and the file)."""


@dataclasses.dataclass(frozen=True)
class SimState:
    """What a simulator returns after ``reset`` and every ``step``.

    Attributes:
        pose: (N, 3) x [m], y [m], yaw [rad] of base_footprint in the odom frame (REP-103: x
            forward, y left, yaw counter-clockwise positive, wrapped to [-pi, pi)).
        twist: (N, 2) measured linear v [m/s] and angular omega [rad/s] in base_footprint.
        scan: (N, 360) LDS-01 ranges [m], beam i at i degrees CCW from base_scan +x; np.inf
            where nothing is within range_max (REP-117); None when the lidar is off.
        collision: (N,) bool, the robot touched an obstacle during this control period.
        time: simulated seconds since the last reset.
    """

    pose: np.ndarray
    twist: np.ndarray
    scan: Optional[np.ndarray]
    collision: np.ndarray
    time: float


def config_dir() -> Path:
    """Return the directory holding ``robot/`` and ``worlds/`` (the installed ``config``).

    Looked up in order: ``$TURTLEBOT_SIM_CONFIG_DIR``; the ``config`` next to the package
    sources (development and ``--symlink-install`` builds); the package's
    ``share/turtlebot_sim/config`` (plain installs).
    """
    env = os.environ.get('TURTLEBOT_SIM_CONFIG_DIR')
    candidates: List[Path] = [Path(env)] if env else []
    here = Path(__file__).resolve().parent
    candidates.append(here.parent / 'config')
    candidates.append(here.parents[3] / 'share' / 'turtlebot_sim' / 'config')
    for candidate in candidates:
        if (candidate / 'worlds').is_dir():
            return candidate
    try:
        # optional: ament_index exists only where ROS is installed
        from ament_index_python.packages import get_package_share_directory
        share = Path(get_package_share_directory('turtlebot_sim')) / 'config'
        if (share / 'worlds').is_dir():
            return share
    except Exception:  # noqa: B902  (ament index missing or package not installed)
        pass
    raise ConfigError('cannot find the turtlebot_sim config directory (tried %s); set '
                      'TURTLEBOT_SIM_CONFIG_DIR' % ', '.join(str(c) for c in candidates))


def read_yaml(path: Path) -> Any:
    """Read a YAML file, turning IO and syntax errors into one-line ConfigErrors."""
    try:
        with open(path, 'r', encoding='utf-8') as stream:
            return yaml.safe_load(stream)
    except OSError as error:
        raise ConfigError('%s: cannot read: %s' % (path, error.strerror or error)) from None
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = ' line %d' % (mark.line + 1) if mark is not None else ''
        problem = getattr(error, 'problem', None) or str(error).splitlines()[0]
        raise ConfigError('%s:%s: not valid YAML: %s' % (path, where, problem)) from None


def _is_number(value: Any) -> bool:
    """Return whether value is a finite int or float (not a bool)."""
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def _positive(name: str, value: float) -> None:
    if not (_is_number(value) and value > 0):
        raise ConfigError('%s must be a positive number, got %r' % (name, value))


@dataclasses.dataclass(frozen=True)
class LidarConfig:
    """LDS-01 facts: beams over 0..2pi, ranges clipped to [range_min, range_max]."""

    num_beams: int = 360
    #: Shortest range the sensor reports [m].
    range_min: float = 0.12
    #: Longest range [m]; beyond it the beam reads inf.
    range_max: float = 3.5
    #: Standard deviation of the Gaussian range noise [m].
    noise_std: float = 0.01
    #: Publishing rate in realtime mode [Hz].
    rate: float = 5.0

    def __post_init__(self) -> None:
        if isinstance(self.num_beams, bool) or not isinstance(self.num_beams, int) \
                or self.num_beams <= 0:
            raise ConfigError('lidar.num_beams must be a positive integer, got %r'
                              % (self.num_beams,))
        _positive('lidar.range_min', self.range_min)
        _positive('lidar.range_max', self.range_max)
        _positive('lidar.rate', self.rate)
        if self.range_min >= self.range_max:
            raise ConfigError('lidar.range_min (%g) must be below lidar.range_max (%g)'
                              % (self.range_min, self.range_max))
        if not (_is_number(self.noise_std) and self.noise_std >= 0):
            raise ConfigError('lidar.noise_std must be a number >= 0, got %r'
                              % (self.noise_std,))

    @property
    def angles(self) -> np.ndarray:
        """Beam angles [rad] in base_scan: beam i at i * 2pi / num_beams."""
        return np.arange(self.num_beams) * (2.0 * math.pi / self.num_beams)


@dataclasses.dataclass(frozen=True)
class RobotConfig:
    """TurtleBot3 Burger geometry and limits (config/robot/burger.yaml)."""

    #: Wheel radius [m].
    wheel_radius: float = 0.033
    #: Distance between the two driven wheels [m].
    wheel_separation: float = 0.160
    #: Linear speed limit [m/s]; commands are clamped to +-this.
    max_linear_velocity: float = 0.22
    #: Angular speed limit [rad/s]; commands are clamped to +-this.
    max_angular_velocity: float = 2.84
    #: Ramp limit on the commanded linear velocity [m/s^2] (physics sim).
    max_linear_acceleration: float = 2.0
    #: Ramp limit on the commanded angular velocity [rad/s^2] (physics sim).
    max_angular_acceleration: float = 12.0
    #: Torque limit of each wheel motor [N m].
    max_wheel_torque: float = 1.4
    #: Wheel speed limit [rad/s] (physics sim): a command needing more is scaled down as a
    #: whole (its curvature kept), so v and omega cannot both be at their limits at once.
    max_wheel_velocity: float = 6.9
    #: Radius of the circle that contains the base [m] (kinematic collision checks).
    footprint_radius: float = 0.105
    #: Mass of base_link [kg] (informative; the URDF carries the masses).
    base_mass: float = 0.8257
    #: Height of base_link above base_footprint [m].
    base_footprint_to_base_link_z: float = 0.010
    #: base_scan origin in base_link (x, y, z) [m].
    base_scan_offset: Tuple[float, float, float] = (-0.032, 0.0, 0.172)
    lidar: LidarConfig = LidarConfig()

    def __post_init__(self) -> None:
        for field in ('wheel_radius', 'wheel_separation', 'max_linear_velocity',
                      'max_angular_velocity', 'max_linear_acceleration',
                      'max_angular_acceleration', 'max_wheel_torque', 'max_wheel_velocity',
                      'footprint_radius',
                      'base_mass'):
            _positive(field, getattr(self, field))
        if not _is_number(self.base_footprint_to_base_link_z):
            raise ConfigError('base_footprint_to_base_link_z must be a finite number, got %r'
                              % (self.base_footprint_to_base_link_z,))
        offset = tuple(self.base_scan_offset) if isinstance(
            self.base_scan_offset, (list, tuple)) else ()
        if len(offset) != 3 or not all(_is_number(v) for v in offset):
            raise ConfigError('base_scan_offset must be [x, y, z] in metres, got %r'
                              % (self.base_scan_offset,))
        object.__setattr__(self, 'base_scan_offset', tuple(float(v) for v in offset))

    @property
    def command_limits(self) -> np.ndarray:
        """(2,) absolute limits of (v, omega)."""
        return np.array([self.max_linear_velocity, self.max_angular_velocity])


def robot_config_from_mapping(data: Mapping[str, Any], source: str = '<dict>') -> RobotConfig:
    """Build a RobotConfig from a mapping (unknown keys are errors that name the key)."""
    if not isinstance(data, Mapping):
        raise ConfigError('%s: the robot entry must be a mapping, got %s'
                          % (source, type(data).__name__))
    known = {f.name for f in dataclasses.fields(RobotConfig)}
    kwargs: Dict[str, Any] = {}
    for key, value in data.items():
        if key not in known:
            raise ConfigError('%s: unknown robot key %r (known: %s)'
                              % (source, key, ', '.join(sorted(known))))
        kwargs[key] = value
    try:
        if 'lidar' in kwargs:
            lidar = kwargs['lidar']
            if not isinstance(lidar, Mapping):
                raise ConfigError('lidar must be a mapping')
            lidar_known = {f.name for f in dataclasses.fields(LidarConfig)}
            unknown = sorted(set(lidar) - lidar_known)
            if unknown:
                raise ConfigError('unknown key lidar.%s (known: %s)'
                                  % (unknown[0], ', '.join(sorted(lidar_known))))
            kwargs['lidar'] = LidarConfig(**lidar)
        if 'base_scan_offset' in kwargs and isinstance(kwargs['base_scan_offset'], list):
            kwargs['base_scan_offset'] = tuple(kwargs['base_scan_offset'])
        return RobotConfig(**kwargs)
    except ConfigError as error:
        raise ConfigError('%s: %s' % (source, error)) from None
    except TypeError as error:
        raise ConfigError('%s: %s' % (source, error)) from None


def load_robot_config(name_or_path: str = 'burger') -> RobotConfig:
    """Load a robot from ``config/robot/<name>.yaml`` (top-level key = the name) or a path."""
    path = Path(name_or_path)
    if path.suffix not in ('.yaml', '.yml'):
        path = config_dir() / 'robot' / ('%s.yaml' % name_or_path)
    if not path.is_file():
        raise ConfigError('robot %r: no file %s' % (name_or_path, path))
    data = read_yaml(path)
    if not isinstance(data, Mapping) or len(data) != 1:
        raise ConfigError('%s: expected one top-level key (the robot name) holding the robot '
                          'facts' % path)
    (_, body), = data.items()
    return robot_config_from_mapping(body, str(path))


def sanitize_commands(commands: Any, num_robots: int,
                      limits: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Check and clamp a batch of (v, omega) commands.

    Args:
        commands: array-like of shape (N, 2) (or (2,) when N == 1).
        num_robots: N.
        limits: (2,) absolute limits of v and omega.

    Returns:
        (clamped commands (N, 2) float64, finite (N,) bool). Rows with a NaN or inf are
        replaced by (0, 0) (the robot stops) and marked False in ``finite``.

    Raises:
        ValueError: the shape is not (N, 2).
    """
    cmd = np.asarray(commands, dtype=np.float64)
    if cmd.shape == (2,) and num_robots == 1:
        cmd = cmd.reshape(1, 2)
    if cmd.shape != (num_robots, 2):
        raise ValueError('commands must have shape (%d, 2) = (v [m/s], omega [rad/s]) per '
                         'robot, got %s' % (num_robots, cmd.shape))
    finite = np.isfinite(cmd).all(axis=1)
    if finite.all():
        return np.clip(cmd, -limits, limits), finite
    cmd = np.where(finite[:, None], cmd, 0.0)
    return np.clip(cmd, -limits, limits), finite


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap angles [rad] to [-pi, pi).

    A Python float takes Python's ``%`` (numpy's ``mod`` bit for bit) without an array round
    trip: the simulators wrap a scalar yaw on every step.
    """
    if type(angle) is float:
        return np.float64((angle + math.pi) % (2.0 * math.pi) - math.pi)
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi


def as_poses(poses: Optional[Any], num_robots: int,
             default: Tuple[float, float, float]) -> np.ndarray:
    """Return poses as a (N, 3) float array; None gives N copies of ``default``."""
    if poses is None:
        return np.tile(np.asarray(default, dtype=np.float64), (num_robots, 1))
    arr = np.asarray(poses, dtype=np.float64)
    if arr.shape == (3,) and num_robots == 1:
        arr = arr.reshape(1, 3)
    if arr.shape != (num_robots, 3):
        raise ValueError('poses must have shape (%d, 3) = (x [m], y [m], yaw [rad]), got %s'
                         % (num_robots, arr.shape))
    if not np.isfinite(arr).all():
        raise ValueError('poses must be finite, got %r' % (arr.tolist(),))
    return arr.copy()
