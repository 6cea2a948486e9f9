"""Simulator worlds from YAML: a flat floor with boxes and cylinders.

File format (``config/worlds/<name>.yaml``)::

    name: obstacle                      # optional, defaults to the file stem
    description: one line               # optional
    start_pose: [0.0, 0.0, 1.5708]      # optional, x [m], y [m], yaw [rad]
    obstacles:                          # optional list, in the frame of start_pose (below)
      - {type: cylinder, position: [x, y], radius: r, height: h}
      - {type: box, position: [x, y], size: [sx, sy, sz], yaw: 0.0}

Obstacles stand on the floor (z = 0).

The frame rule: what a world fixes is where its obstacles are **relative to the robot's
start**. Positions and yaws are written in the odom frame of a robot that starts at the
world's ``start_pose`` (default (0, 0, pi/2): the origin, heading +y, the paper's frame). A
simulator that starts the robot elsewhere (its own ``start_pose``, e.g. the sim node's
(0, 0, 0) facing +x, like Gazebo and a real robot's odom) moves every obstacle rigidly with
the start (:func:`place_world`), so the robot sees the same scene: the ``obstacle`` world's
cylinder is 0.5 m straight ahead either way. With the world's own start pose nothing moves.

Errors name the file and the key, e.g.
``config/worlds/bad.yaml: obstacles[1].radius must be a positive number, got -1``.
"""
import dataclasses
import math
from pathlib import Path
from typing import Any, List, Mapping, Optional, Tuple

import numpy as np

from turtlebot_sim import raycast
from turtlebot_sim.types import config_dir, ConfigError, DEFAULT_START_POSE, read_yaml

WORLD_KEYS = ('name', 'description', 'start_pose', 'obstacles')
OBSTACLE_KEYS = {
    'cylinder': ('type', 'position', 'radius', 'height'),
    'box': ('type', 'position', 'size', 'yaw'),
}


class WorldError(ConfigError):
    """A world file is missing or malformed; the message names the file and the key."""


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """A static obstacle standing on the floor.

    Attributes:
        kind: 'cylinder' or 'box'.
        position: (x, y) [m] of its centre in the world (odom) frame.
        radius: cylinder radius [m] (0 for boxes).
        size: box extents (sx, sy, sz) [m]; for cylinders (2r, 2r, height).
        yaw: box rotation about z [rad] (0 for cylinders).
    """

    kind: str
    position: Tuple[float, float]
    size: Tuple[float, float, float]
    radius: float = 0.0
    yaw: float = 0.0

    @property
    def height(self) -> float:
        return self.size[2]


@dataclasses.dataclass(frozen=True)
class World:
    """A loaded world: name, start pose and obstacles."""

    name: str
    start_pose: Tuple[float, float, float] = DEFAULT_START_POSE
    obstacles: Tuple[Obstacle, ...] = ()
    description: str = ''
    source: str = '<builtin>'


def _number(value: Any, where: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise WorldError('%s must be a finite number, got %r' % (where, value))
    if positive and value <= 0:
        raise WorldError('%s must be a positive number, got %r' % (where, value))
    return float(value)


def _vector(value: Any, length: int, where: str, positive: bool = False) -> Tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise WorldError('%s must be a list of %d numbers, got %r' % (where, length, value))
    return tuple(_number(v, '%s[%d]' % (where, i), positive) for i, v in enumerate(value))


def _obstacle(entry: Any, where: str) -> Obstacle:
    if not isinstance(entry, Mapping):
        raise WorldError('%s must be a mapping with a type, got %r' % (where, entry))
    kind = entry.get('type')
    if kind not in OBSTACLE_KEYS:
        raise WorldError('%s.type must be one of %s, got %r'
                         % (where, ', '.join(sorted(OBSTACLE_KEYS)), kind))
    for key in entry:
        if key not in OBSTACLE_KEYS[kind]:
            raise WorldError('%s: unknown key %r for a %s (known: %s)'
                             % (where, key, kind, ', '.join(OBSTACLE_KEYS[kind])))
    if 'position' not in entry:
        raise WorldError('%s.position is missing ([x, y] in metres)' % where)
    position = _vector(entry['position'], 2, where + '.position')
    if kind == 'cylinder':
        for key in ('radius', 'height'):
            if key not in entry:
                raise WorldError('%s.%s is missing (metres)' % (where, key))
        radius = _number(entry['radius'], where + '.radius', positive=True)
        height = _number(entry['height'], where + '.height', positive=True)
        return Obstacle('cylinder', position, (2 * radius, 2 * radius, height), radius=radius)
    if 'size' not in entry:
        raise WorldError('%s.size is missing ([sx, sy, sz] in metres)' % where)
    size = _vector(entry['size'], 3, where + '.size', positive=True)
    yaw = _number(entry.get('yaw', 0.0), where + '.yaw')
    return Obstacle('box', position, size, yaw=yaw)


def world_from_mapping(data: Any, source: str, default_name: str = 'world') -> World:
    """Validate a parsed world mapping; errors are prefixed with ``source``."""
    try:
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise WorldError('the top level must be a mapping with keys %s, got %s'
                             % (', '.join(WORLD_KEYS), type(data).__name__))
        for key in data:
            if key not in WORLD_KEYS:
                raise WorldError('unknown key %r (known: %s)' % (key, ', '.join(WORLD_KEYS)))
        name = data.get('name', default_name)
        if not isinstance(name, str) or not name:
            raise WorldError('name must be a non-empty string, got %r' % (name,))
        description = data.get('description', '')
        if not isinstance(description, str):
            raise WorldError('description must be a string, got %r' % (description,))
        start = DEFAULT_START_POSE
        if data.get('start_pose') is not None:
            start = _vector(data['start_pose'], 3, 'start_pose')
        raw = data.get('obstacles') or []
        if not isinstance(raw, list):
            raise WorldError('obstacles must be a list, got %s' % type(raw).__name__)
        obstacles = tuple(_obstacle(e, 'obstacles[%d]' % i) for i, e in enumerate(raw))
    except WorldError as error:
        raise WorldError('%s: %s' % (source, error)) from None
    return World(name=name, start_pose=tuple(start), obstacles=obstacles,
                 description=description, source=source)


def world_path(name_or_path: str) -> Path:
    """Resolve a world name (``empty``, ``obstacle``, ``cluttered``) or a YAML path."""
    path = Path(name_or_path)
    if path.suffix in ('.yaml', '.yml') or path.parent != Path('.'):
        return path
    return config_dir() / 'worlds' / ('%s.yaml' % name_or_path)


def available_worlds() -> List[str]:
    """Names of the worlds shipped in config/worlds/."""
    return sorted(p.stem for p in (config_dir() / 'worlds').glob('*.yaml'))


def load_world(name_or_path: Optional[str] = 'empty') -> World:
    """Load a world by name or path; a missing or malformed file raises WorldError."""
    if name_or_path is None or name_or_path == '':
        name_or_path = 'empty'
    path = world_path(str(name_or_path))
    if not path.is_file():
        hint = ''
        try:
            hint = ' (known worlds: %s)' % ', '.join(available_worlds())
        except ConfigError:
            pass
        raise WorldError('world %r: no such file %s%s' % (str(name_or_path), path, hint))
    try:
        data = read_yaml(path)
    except ConfigError as error:
        raise WorldError(str(error)) from None
    return world_from_mapping(data, str(path), default_name=path.stem)


def place_world(world: World, start_pose: Tuple[float, float, float]) -> World:
    """Return ``world`` as seen from a robot starting at ``start_pose`` (the frame rule above).

    Each obstacle is moved by the rigid transform that takes the world's start pose to
    ``start_pose``: p' = s + R(yaw_s - yaw_w) (p - w), yaw' = yaw + (yaw_s - yaw_w). When the
    two poses are equal the world is returned unchanged (bit for bit).
    """
    start = tuple(float(v) for v in start_pose)
    own = tuple(float(v) for v in world.start_pose)
    if start == own:
        return world
    turn = start[2] - own[2]
    c, s = math.cos(turn), math.sin(turn)
    moved = []
    for obstacle in world.obstacles:
        dx, dy = obstacle.position[0] - own[0], obstacle.position[1] - own[1]
        position = (start[0] + c * dx - s * dy, start[1] + s * dx + c * dy)
        yaw = obstacle.yaw + turn if obstacle.kind == 'box' else 0.0
        moved.append(dataclasses.replace(obstacle, position=position, yaw=yaw))
    return dataclasses.replace(world, start_pose=start, obstacles=tuple(moved))


class ObstacleField:
    """Vectorised 2D geometry of a world's obstacles (footprints on the floor)."""

    def __init__(self, obstacles: Tuple[Obstacle, ...]) -> None:
        cyl = [o for o in obstacles if o.kind == 'cylinder']
        box = [o for o in obstacles if o.kind == 'box']
        self.cyl_xy = np.array([o.position for o in cyl], dtype=np.float64).reshape(-1, 2)
        self.cyl_r = np.array([o.radius for o in cyl], dtype=np.float64)
        self.box_xy = np.array([o.position for o in box], dtype=np.float64).reshape(-1, 2)
        self.box_half = np.array([o.size[:2] for o in box], dtype=np.float64).reshape(-1, 2) / 2
        self.box_cos = np.cos([o.yaw for o in box])
        self.box_sin = np.sin([o.yaw for o in box])
        self.cyl_height = np.array([o.height for o in cyl], dtype=np.float64)
        self.box_height = np.array([o.height for o in box], dtype=np.float64)
        self.empty = not obstacles
        # Packed rows for the compiled ray casts (turtlebot_sim.raycast).
        self.cylinders = np.column_stack([self.cyl_xy, self.cyl_r, self.cyl_height]
                                         ).reshape(-1, 4)
        self.boxes = np.column_stack([self.box_xy, self.box_half, self.box_cos, self.box_sin,
                                      self.box_height]).reshape(-1, 7)
        # The same as Python floats, for point_clearance.
        self._cyl = [tuple(map(float, xy)) for xy in self.cyl_xy]
        self._cyl_r = [float(r) for r in self.cyl_r]
        self._box = [(tuple(map(float, xy)), tuple(map(float, half)), float(c), float(s))
                     for xy, half, c, s in zip(self.box_xy, self.box_half, self.box_cos,
                                               self.box_sin)]

    def clearance(self, xy: np.ndarray) -> np.ndarray:
        """(N,) distance [m] from each point (N, 2) to the nearest obstacle (0 inside one)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        best = np.full(len(xy), np.inf)
        if len(self.cyl_r):
            d = np.linalg.norm(xy[:, None, :] - self.cyl_xy[None], axis=2) - self.cyl_r[None]
            best = np.minimum(best, np.maximum(d, 0.0).min(axis=1))
        if len(self.box_half):
            rel = xy[:, None, :] - self.box_xy[None]
            lx = rel[..., 0] * self.box_cos + rel[..., 1] * self.box_sin
            ly = -rel[..., 0] * self.box_sin + rel[..., 1] * self.box_cos
            qx = np.maximum(np.abs(lx) - self.box_half[:, 0], 0.0)
            qy = np.maximum(np.abs(ly) - self.box_half[:, 1], 0.0)
            best = np.minimum(best, np.hypot(qx, qy).min(axis=1))
        return best

    def point_clearance(self, x: float, y: float) -> float:
        """:meth:`clearance` of one point, on Python floats (the simulators ask every step).

        The same distance up to rounding (``math.hypot`` where clearance takes a vector norm).
        """
        best = math.inf
        for (cx, cy), r in zip(self._cyl, self._cyl_r):
            best = min(best, max(math.hypot(x - cx, y - cy) - r, 0.0))
        for (bx, by), (hx, hy), bc, bs in self._box:
            rx, ry = x - bx, y - by
            qx = max(abs(rx * bc + ry * bs) - hx, 0.0)
            qy = max(abs(-rx * bs + ry * bc) - hy, 0.0)
            best = min(best, math.hypot(qx, qy))
        return best

    def first_hits(self, origin: np.ndarray, dx: np.ndarray, dy: np.ndarray,
                   t_min: Any = 0.0, height: Optional[float] = None) -> np.ndarray:
        """(N, B) distance along each ray to the first obstacle it meets, inf if none.

        Ray (n, b) starts at ``origin[n]`` (N, 2) [m] with the unit direction
        (``dx[n, b]``, ``dy[n, b]``) (N, B), and counts from ``t_min`` (a scalar or (N, B)
        [m]): an obstacle is met where the ray enters it at t >= t_min, and at t_min itself
        when the ray's start (at t_min) lies inside it. Obstacles are vertical prisms
        (circles and rotated rectangles); with ``height``, those no taller than that (the scan
        plane above the floor) are not seen. Compiled: :func:`turtlebot_sim.raycast.first_hits`.
        """
        origin = np.ascontiguousarray(origin, dtype=np.float64).reshape(-1, 2)
        dx = np.asarray(dx, dtype=np.float64)
        dy = np.asarray(dy, dtype=np.float64)
        t_min = np.broadcast_to(np.asarray(t_min, dtype=np.float64), dx.shape)
        return raycast.first_hits(origin, dx, dy, t_min,
                                  -math.inf if height is None else float(height),
                                  self.cylinders, self.boxes)
