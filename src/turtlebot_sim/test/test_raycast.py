"""The compiled ray casts give the numpy formulas' results bit for bit."""
import math
from typing import Any

import numpy as np
import pytest
from turtlebot_sim import raycast
from turtlebot_sim.bullet import BulletSim
from turtlebot_sim.kinematic import KinematicSim
from turtlebot_sim.worlds import load_world, Obstacle, ObstacleField, World


# -- the numpy formulas (the simulators' ray casts before they were compiled) ----------------
def _nearer(best, t_in, t_out, crosses, t_min):
    t = np.maximum(t_in, t_min)
    ok = crosses & (t_out >= t_min) & (t < best)
    return np.where(ok, t, best)


def numpy_first_hits(field: ObstacleField, origin, dx, dy, t_min: Any = 0.0, height=None):
    origin = np.asarray(origin, dtype=np.float64).reshape(-1, 2)
    best = np.full(np.shape(dx), np.inf)
    for (cx, cy), r, h in zip(field.cyl_xy, field.cyl_r, field.cyl_height):
        if height is not None and h <= height:
            continue
        fx = (cx - origin[:, 0])[:, None]
        fy = (cy - origin[:, 1])[:, None]
        b = fx * dx + fy * dy
        disc = b * b - (fx * fx + fy * fy - r * r)
        root = np.sqrt(np.maximum(disc, 0.0))
        best = _nearer(best, b - root, b + root, disc >= 0, t_min)
    for (bx, by), (hx, hy), bc, bs, h in zip(field.box_xy, field.box_half, field.box_cos,
                                             field.box_sin, field.box_height):
        if height is not None and h <= height:
            continue
        rx, ry = origin[:, 0] - bx, origin[:, 1] - by
        lx = (rx * bc + ry * bs)[:, None]
        ly = (-rx * bs + ry * bc)[:, None]
        ldx = dx * bc + dy * bs
        ldy = -dx * bs + dy * bc
        with np.errstate(divide='ignore', invalid='ignore'):
            t1x, t2x = (-hx - lx) / ldx, (hx - lx) / ldx
            t1y, t2y = (-hy - ly) / ldy, (hy - ly) / ldy
        t_near = np.maximum(np.minimum(t1x, t2x), np.minimum(t1y, t2y))
        t_far = np.minimum(np.maximum(t1x, t2x), np.maximum(t1y, t2y))
        best = _nearer(best, t_near, t_far, t_near <= t_far, t_min)
    return best


def numpy_scan(sim: BulletSim, origin: np.ndarray, rot: np.ndarray, noise) -> np.ndarray:
    lidar = sim.robot.lidar
    sensor = origin + rot @ sim._scan_offset
    dirs = sim._beam_dirs @ rot.T
    flat = np.hypot(dirs[:, 0], dirs[:, 1])
    t = numpy_first_hits(sim._field, sensor[None, :2], (dirs[:, 0] / flat)[None],
                         (dirs[:, 1] / flat)[None], t_min=lidar.range_min * flat,
                         height=float(sensor[2]))[0] / flat
    down = -dirs[:, 2]
    if float(down.max()) * 2.0 * lidar.range_max >= sensor[2]:
        with np.errstate(divide='ignore'):
            floor = np.where(down > 0, sensor[2] / down, np.inf)
        t = np.minimum(t, np.where(floor >= lidar.range_min, floor, np.inf))
    hit = t <= lidar.range_max
    ranges = np.where(hit, t, lidar.range_max)
    if noise is not None:
        ranges = np.clip(ranges + noise, lidar.range_min, lidar.range_max)
    ranges[~hit] = np.inf
    return ranges


def rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), as PyBullet's quaternion-from-Euler gives it."""
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


# A scene with what the formulas branch on: a cylinder and boxes taller and lower than the
# scan plane, an axis-aligned box (rays parallel to its sides: inf and NaN bounds) and a
# rotated one, and a cylinder the rays start inside.
SCENE = World(name='scene', start_pose=(0.0, 0.0, 0.0), obstacles=(
    Obstacle(kind='cylinder', position=(0.5, 0.0), size=(0.2, 0.2, 0.5), radius=0.1),
    Obstacle(kind='cylinder', position=(-0.3, 0.4), size=(0.4, 0.4, 0.1), radius=0.2),
    Obstacle(kind='box', position=(0.0, -0.8), size=(1.0, 0.2, 0.4)),
    Obstacle(kind='box', position=(-1.2, 0.0), size=(0.3, 0.6, 0.4), yaw=0.7),
    Obstacle(kind='box', position=(1.5, 1.5), size=(0.3, 0.3, 0.1)),
))


@pytest.mark.parametrize('world', ['obstacle', 'cluttered', 'empty', SCENE])
def test_the_compiled_lidar_equals_the_numpy_formulas_bit_for_bit(world) -> None:
    # Poses over the whole world, tilted up to 10 degrees so some beams meet the floor, some
    # inside an obstacle or on a box's side, with and without range noise.
    sim = BulletSim(world=world, lidar=True, lidar_noise_std=0.01)
    rng = np.random.default_rng(11)
    try:
        floor_hits = 0
        for k in range(300):
            x, y = rng.uniform(-2.0, 2.0, 2)
            if k % 50 == 0:
                x, y = 0.5, 0.0  # on the first cylinder's axis
            yaw = rng.uniform(-math.pi, math.pi) if k % 7 else rng.choice([0.0, math.pi / 2])
            tilt = rng.uniform(-0.17, 0.17, 2) if k % 3 else (0.0, 0.0)
            rot = rotation(tilt[0], tilt[1], yaw)
            origin = np.array([x, y, sim.robot.base_footprint_to_base_link_z])
            noise = rng.normal(0.0, 0.01, 360) if k % 2 else None
            expected = numpy_scan(sim, origin, rot, noise)
            sensor = origin + rot @ sim._scan_offset
            got = raycast.lidar_ranges(sensor, sim._beam_dirs @ rot.T, sim.robot.lidar.range_min,
                                       sim.robot.lidar.range_max,
                                       np.zeros(0) if noise is None else noise,
                                       sim._field.cylinders, sim._field.boxes)
            assert got.tobytes() == expected.tobytes(), (k, np.flatnonzero(got != expected))
            floor_hits += int(np.isfinite(expected).sum()) if world == 'empty' else 0
        if world == 'empty':
            assert floor_hits > 0  # the tilted scans did reach the floor
    finally:
        sim.close()


def test_the_simulators_scan_is_the_compiled_one() -> None:
    sim = BulletSim(world='obstacle', lidar=True, lidar_noise_std=0.01, seed=4)
    try:
        state = sim.reset(seed=4)
        reference = np.random.default_rng(4)
        rot = rotation(0.0, 0.0, state.pose[0, 2])
        origin = np.array([*state.pose[0, :2], sim.robot.base_footprint_to_base_link_z])
        expected = numpy_scan(sim, origin, rot, reference.normal(0.0, 0.01, 360))
        np.testing.assert_allclose(state.scan[0], expected, atol=1e-9)
        assert np.isfinite(state.scan[0]).sum() > 0
    finally:
        sim.close()


@pytest.mark.parametrize('world', ['cluttered', SCENE])
def test_first_hits_equals_the_numpy_formulas_for_many_origins(world) -> None:
    field = ObstacleField((load_world(world) if isinstance(world, str) else world).obstacles)
    rng = np.random.default_rng(5)
    origin = rng.uniform(-2.0, 2.0, (16, 2))
    origin[0] = (0.5, 0.0)
    angles = np.concatenate([rng.uniform(-math.pi, math.pi, (16, 200)),
                             np.tile(np.arange(8) * math.pi / 4, (16, 1))], axis=1)
    dx, dy = np.cos(angles), np.sin(angles)
    dx[:, -8:] = np.round(dx[:, -8:])  # exact axis directions: zero components
    dy[:, -8:] = np.round(dy[:, -8:])
    for t_min, height in ((0.0, None), (0.12, 0.2), (rng.uniform(0, 0.3, dx.shape), 0.05)):
        expected = numpy_first_hits(field, origin, dx, dy, t_min, height)
        got = field.first_hits(origin, dx, dy, t_min, height)
        assert got.tobytes() == expected.tobytes()
        assert np.isfinite(got).any()


def test_the_kinematic_scan_sees_the_obstacle_where_it_stands() -> None:
    sim = KinematicSim(num_robots=1, world='obstacle', lidar=True)
    state = sim.reset()
    # The cylinder (radius 0.1 m) is 0.5 m straight ahead of the start: the beam straight
    # ahead meets it 0.4 m from the robot's centre, less the sensor's offset.
    ahead = state.scan[0, 0]
    assert 0.3 < ahead < 0.45
    assert np.isinf(state.scan[0, 180])
