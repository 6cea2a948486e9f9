"""PyBullet Burger: drive and turn accuracy, limits, lidar geometry, collisions, determinism."""
import math

import numpy as np
import pytest
from turtlebot_sim.bullet import BulletSim
from turtlebot_sim.kinematic import KinematicSim


def run(sim: BulletSim, command, steps: int, settle: int = 5):
    """Hold a command for ``steps`` periods, then command zero for ``settle`` periods."""
    for _ in range(steps):
        state = sim.step(np.array([command]))
    for _ in range(settle):
        state = sim.step(np.zeros((1, 2)))
    return state


@pytest.fixture
def empty_sim():
    sim = BulletSim(world='empty', lidar=False)
    yield sim
    sim.close()


def test_start_pose_and_drive_one_metre(empty_sim: BulletSim) -> None:
    start = empty_sim.reset()
    np.testing.assert_allclose(start.pose, [[0.0, 0.0, math.pi / 2]], atol=1e-6)
    moving = run(empty_sim, [0.2, 0.0], 30, settle=0)
    assert moving.twist[0, 0] == pytest.approx(0.2, rel=0.05)
    state = run(empty_sim, [0.2, 0.0], 20)
    assert state.time == pytest.approx(5.5)
    dx, dy = state.pose[0, :2] - start.pose[0, :2]
    # Acceptance is 5%; the physics does far better, so guard against regressions at 1%.
    assert dy == pytest.approx(1.0, rel=0.01)
    assert abs(dx) < 0.01
    assert abs(state.twist[0, 0]) < 0.01


def test_turn_pi(empty_sim: BulletSim) -> None:
    start = empty_sim.reset()
    state = run(empty_sim, [0.0, 1.0], 31)   # 3.1 s of 1 rad/s; then stop
    turned = (state.pose[0, 2] - start.pose[0, 2]) % (2 * math.pi)
    assert turned == pytest.approx(3.1, rel=0.01)
    assert np.linalg.norm(state.pose[0, :2]) < 0.02   # turns on the spot


def test_commands_are_clamped(empty_sim: BulletSim) -> None:
    empty_sim.reset()
    state = run(empty_sim, [1.0, 0.0], 20, settle=0)
    assert state.twist[0, 0] == pytest.approx(0.22, rel=0.05)
    state = run(empty_sim, [0.0, 50.0], 20, settle=0)
    assert state.twist[0, 1] == pytest.approx(2.84, rel=0.05)


def test_non_finite_command_stops(empty_sim: BulletSim) -> None:
    empty_sim.reset()
    run(empty_sim, [0.2, 0.0], 10, settle=0)
    state = run(empty_sim, [np.nan, 0.0], 10, settle=0)
    assert abs(state.twist[0, 0]) < 0.01


def test_obstacle_in_scan_matches_geometry() -> None:
    sim = BulletSim(world='obstacle', lidar=True, lidar_noise_std=0.0)
    kin = KinematicSim(world='obstacle', lidar=True)
    try:
        for pose in ([0.0, 0.0, math.pi / 2], [0.6, 0.1, 2.0], [-0.5, 0.9, -0.4]):
            scan = sim.reset(poses=np.array([pose])).scan[0]
            exact = kin.reset(poses=np.array([pose])).scan[0]
            # Bearing: the nearest beam is the analytic one (within the 1 degree beam step).
            assert abs(int(np.argmin(scan)) - int(np.argmin(exact))) <= 1
            finite = np.isfinite(exact) & np.isfinite(scan)
            assert finite.sum() >= 10
            np.testing.assert_allclose(scan[finite], exact[finite], atol=0.03)
            assert np.array_equal(np.isinf(scan), np.isinf(exact)) or \
                np.sum(np.isinf(scan) != np.isinf(exact)) <= 2    # grazing beams
        start = sim.reset().scan[0]
        assert start[0] == pytest.approx(0.5 + 0.032 - 0.1, abs=0.03)
        assert np.isinf(start[90:270]).all()
    finally:
        sim.close()


def bullet_ray_scan(sim: BulletSim, sensor: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Return the ranges PyBullet's own ray test gives for beams ``dirs`` from ``sensor``."""
    import pybullet
    lidar = sim.robot.lidar
    hits = pybullet.rayTestBatch(sensor + lidar.range_min * dirs, sensor + lidar.range_max * dirs,
                                 physicsClientId=sim.physics_client)
    ids = np.array([h[0] for h in hits])
    fraction = np.array([h[2] for h in hits])
    ranges = lidar.range_min + fraction * (lidar.range_max - lidar.range_min)
    # The robot's own links lie within range_min of the sensor: only the floor and obstacles.
    assert set(ids[ids >= 0]) <= set(sim._obstacle_ids) | {sim._plane_id}
    return np.where(ids >= 0, ranges, np.inf)


@pytest.mark.parametrize('world', ['obstacle', 'cluttered'])
def test_the_closed_form_lidar_equals_pybullets_ray_test(world: str) -> None:
    # Random sensor poses over the world, tilted up to 3 degrees (a robot pushing or tipping),
    # some of them against or inside an obstacle.
    import pybullet
    sim = BulletSim(world=world, lidar=True, lidar_noise_std=0.0)
    rng = np.random.default_rng(3)
    try:
        compared = inside = grazing = 0
        for _ in range(60):
            x, y = rng.uniform(-1.9, 1.9, 2)
            yaw, roll, pitch = rng.uniform(-math.pi, math.pi), *rng.uniform(-0.05, 0.05, 2)
            quat = pybullet.getQuaternionFromEuler([roll, pitch, yaw])
            rot = np.array(pybullet.getMatrixFromQuaternion(quat)).reshape(3, 3)
            origin = np.array([x, y, sim.robot.base_footprint_to_base_link_z])
            # The robot stands there too: the rays must pass its own links.
            com = origin + rot @ sim._com_offset
            pybullet.resetBasePositionAndOrientation(sim._robot_id, com.tolist(), quat,
                                                     physicsClientId=sim.physics_client)
            angles = sim.robot.lidar.angles
            sensor = origin + rot @ np.asarray(sim.robot.base_scan_offset)
            dirs = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], 1) @ rot.T
            ours = sim._scan(origin, rot)[0]
            theirs = bullet_ray_scan(sim, sensor, dirs)
            # PyBullet's convex ray cast is iterative: a few millimetres off on the curved side
            # of a cylinder at grazing angles, where the closed form is exact (below). A beam
            # that grazes an edge may hit in one and miss (or hit something farther) in the
            # other: two per scan at most.
            # A beam whose start (range_min out) lies inside an obstacle meets it there (as
            # the kinematic sim's scan clamps to range_min); PyBullet is inconsistent there
            # (range_min for some beams, the obstacle passed for others): not compared.
            starts = sensor + sim.robot.lidar.range_min * dirs
            started_inside = sim._field.clearance(starts[:, :2]) == 0.0
            assert (ours[started_inside] == sim.robot.lidar.range_min).all()
            inside += int(started_inside.sum())
            with np.errstate(invalid='ignore'):
                close = (np.isinf(ours) & np.isinf(theirs) | (np.abs(ours - theirs) <= 6e-3)
                         | started_inside)
            assert (~close).sum() <= 2, (x, y, yaw, roll, pitch, ours[~close], theirs[~close])
            grazing += int((~close).sum())
            hit = close & np.isfinite(ours) & ~started_inside
            if world == 'obstacle' and hit.any():
                points = sensor + ours[hit, None] * dirs[hit]
                side = points[:, 2] > 1e-9           # the others end on the floor (z = 0)
                np.testing.assert_allclose(points[~side, 2], 0.0, atol=1e-12)
                axis = np.asarray(sim.world.obstacles[0].position)
                np.testing.assert_allclose(np.hypot(*(points[side, :2] - axis).T), 0.1,
                                           rtol=0, atol=1e-9)
            compared += int(hit.sum())
        assert grazing <= 0.002 * 360 * 60
        assert compared > (500 if world == 'obstacle' else 10000)
        if world == 'cluttered':
            assert inside >= 1          # beams that start inside an obstacle were exercised
    finally:
        sim.close()


def test_lidar_noise_level() -> None:
    sim = BulletSim(world='cluttered', lidar=True, lidar_noise_std=0.01, seed=1)
    exact = BulletSim(world='cluttered', lidar=True, lidar_noise_std=0.0)
    try:
        pose = np.array([[0.0, 0.0, 0.3]])
        noisy, clean = sim.reset(poses=pose).scan[0], exact.reset(poses=pose).scan[0]
        assert np.isfinite(clean).all()      # walls all around
        err = noisy - clean
        assert 0.008 < err.std() < 0.012 and abs(err.mean()) < 0.003
        assert noisy.min() >= 0.12 and noisy.max() <= 3.5
    finally:
        sim.close()
        exact.close()


def test_collision_reported() -> None:
    sim = BulletSim(world='obstacle', lidar=False)
    try:
        sim.reset()
        flags = [bool(sim.step(np.array([[0.2, 0.0]])).collision[0]) for _ in range(40)]
        assert not any(flags[:8])        # 0.5 - 0.1 - ~0.07 m front: first contact ~1.6 s
        assert any(flags)
        first = flags.index(True)
        assert 10 <= first <= 25
        assert sim.state.pose[0, 1] < 0.5 - 0.1     # the obstacle blocks it
        sim.reset()
        flags = [bool(sim.step(np.array([[-0.2, 0.0]])).collision[0]) for _ in range(20)]
        assert not any(flags)
    finally:
        sim.close()


def rollout(seed: int, reset_twice: bool = False):
    sim = BulletSim(world='cluttered', lidar=True, lidar_noise_std=0.01, seed=seed)
    try:
        commands = np.random.default_rng(7).uniform([-0.22, -2.84], [0.22, 2.84], (40, 2))
        if reset_twice:
            sim.reset(seed=seed + 1)
            for cmd in commands[:13]:
                sim.step(cmd[None])
        states = [sim.reset(seed=seed)] + [sim.step(cmd[None]) for cmd in commands]
        return (np.array([s.pose for s in states]), np.array([s.scan for s in states]),
                np.array([s.twist for s in states]))
    finally:
        sim.close()


def test_noise_stream_continues_across_resets() -> None:
    sim = BulletSim(world='cluttered', lidar=True, seed=2)
    try:
        first, second = sim.reset(seed=2).scan, sim.reset().scan
        assert not np.array_equal(first, second)
        np.testing.assert_array_equal(sim.reset(seed=2).scan, first)
    finally:
        sim.close()


def test_determinism() -> None:
    a = rollout(seed=5)
    b = rollout(seed=5, reset_twice=True)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    c = rollout(seed=6)
    np.testing.assert_array_equal(a[0], c[0])          # noise does not change physics
    assert not np.array_equal(a[1], c[1])             # but the scans differ
    path = np.linalg.norm(np.diff(a[0][:, 0, :2], axis=0), axis=1).sum()
    assert path > 0.2                                  # the robot moved


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match='control_period'):
        BulletSim(control_period=0.0)
    with pytest.raises(ValueError, match='lidar_noise_std'):
        BulletSim(lidar_noise_std=-1.0)
    sim = BulletSim(lidar=False)
    try:
        with pytest.raises(ValueError, match=r'shape \(1, 2\)'):
            sim.step(np.zeros((2, 2)))
    finally:
        sim.close()
    sim.close()   # idempotent


def test_box_collision_in_cluttered_world() -> None:
    sim = BulletSim(world='cluttered', lidar=False)
    try:
        # Facing the east wall (inner face x = 2.0) from x = 1.6, nothing in between.
        sim.reset(poses=np.array([[1.6, -0.2, 0.0]]))
        flags = [bool(sim.step(np.array([[0.2, 0.0]])).collision[0]) for _ in range(40)]
        first = flags.index(True)
        # The front of the robot (0.038 m ahead of the axle) meets the wall at x = 1.962.
        assert 1.962 - 0.03 < 1.6 + 0.02 * first < 1.962 + 0.03
        assert sim.state.pose[0, 0] < 1.97
    finally:
        sim.close()


def test_physics_agrees_with_kinematics_within_wheel_limits() -> None:
    """For commands the wheels can follow, the two fidelities differ only by the ramp/slip."""
    sim, kin = BulletSim(lidar=False), KinematicSim()
    try:
        for command in ([0.15, 0.5], [0.1, -1.5], [0.2, 0.2], [-0.1, 0.8]):
            physics, ideal = sim.reset(), kin.reset()
            for _ in range(30):
                physics = sim.step(np.array([command]))
                ideal = kin.step(np.array([command]))
            assert np.linalg.norm(physics.pose[0, :2] - ideal.pose[0, :2]) < 0.03
            yaw_error = (physics.pose[0, 2] - ideal.pose[0, 2] + math.pi) % (2 * math.pi) - math.pi
            assert abs(yaw_error) < 0.12
    finally:
        sim.close()


def drive_into_the_obstacle(physics_timestep: float):
    """Drive at top speed from the origin at seven headings around the obstacle.

    Returns, per heading, (the step of first contact, the pose there, the pose after
    pressing on for 3 s).
    """
    sim = BulletSim(world='obstacle', lidar=False, physics_timestep=physics_timestep)
    outcomes = []
    try:
        for yaw in np.linspace(math.pi / 2 - 0.5, math.pi / 2 + 0.5, 7):
            state = sim.reset(poses=np.array([[0.0, 0.0, yaw]]))
            first = None
            for step in range(60):
                state = sim.step(np.array([[0.22, 0.0]]))
                if first is None and bool(state.collision[0]):
                    first, touch = step, state.pose[0].copy()
            pressed = state.pose[0].copy()
            outcomes.append((first, touch if first is not None else None, pressed))
    finally:
        sim.close()
    return outcomes


def test_the_default_physics_step_drives_and_collides_as_a_fine_one() -> None:
    """Compare the default step (1/60 s, 6 per period) with 1/240 s (PyBullet's default).

    The same control step of first contact, the same pose there and after pressing against
    the obstacle for 3 s, within 2 mm (a 0.1 s step drives 22 mm), and the robot stays out
    of it; past the obstacle, the same pose within 0.2% of the 1.3 m driven (the command
    ramp's steps differ).
    """
    assert BulletSim(lidar=False).substeps == 6
    fine = drive_into_the_obstacle(1.0 / 240.0)
    default = drive_into_the_obstacle(BulletSim(lidar=False).physics_timestep)
    assert sum(first is not None for first, _, _ in fine) == 5   # two headings miss it
    for (first_f, touch_f, pressed_f), (first_d, touch_d, pressed_d) in zip(fine, default):
        assert first_d == first_f
        if first_f is not None:
            np.testing.assert_allclose(touch_d[:2], touch_f[:2], atol=2e-3)
            np.testing.assert_allclose(pressed_d[:2], pressed_f[:2], atol=2e-3)
            # The cylinder (radius 0.1 at (0, 0.5)) holds the robot's front off.
            assert math.hypot(pressed_d[0], pressed_d[1] - 0.5) > 0.1 + 0.03
        else:
            np.testing.assert_allclose(pressed_d[:2], pressed_f[:2], atol=2.6e-3)
