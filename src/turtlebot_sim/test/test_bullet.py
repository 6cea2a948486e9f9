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
    assert dy == pytest.approx(1.0, rel=0.05)
    assert abs(dx) < 0.05
    assert abs(state.twist[0, 0]) < 0.01


def test_turn_pi(empty_sim: BulletSim) -> None:
    start = empty_sim.reset()
    state = run(empty_sim, [0.0, 1.0], 31)   # 3.1 s of 1 rad/s; then stop
    turned = (state.pose[0, 2] - start.pose[0, 2]) % (2 * math.pi)
    assert turned == pytest.approx(3.1, rel=0.05)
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
            sim.reset()
            for cmd in commands[:13]:
                sim.step(cmd[None])
        states = [sim.reset()] + [sim.step(cmd[None]) for cmd in commands]
        return (np.array([s.pose for s in states]), np.array([s.scan for s in states]),
                np.array([s.twist for s in states]))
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
    assert np.abs(a[0][-1, 0, :2]).max() > 0.05       # the robot moved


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
