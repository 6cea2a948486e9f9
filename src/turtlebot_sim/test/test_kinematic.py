"""The paper's kinematic simulator: exact equations, limits, vectorisation, obstacles."""
import math

import numpy as np
import pytest
from turtlebot_sim.kinematic import KinematicSim


def test_straight_line_follows_the_equations() -> None:
    sim = KinematicSim()
    state = sim.reset()
    np.testing.assert_allclose(state.pose, [[0.0, 0.0, math.pi / 2]])
    for _ in range(50):
        state = sim.step(np.array([[0.2, 0.0]]))
    np.testing.assert_allclose(state.pose[0, :2], [0.0, 1.0], atol=1e-12)
    assert state.time == pytest.approx(5.0)
    np.testing.assert_allclose(state.twist, [[0.2, 0.0]])
    assert state.scan is None and not state.collision.any()


def test_one_euler_step_uses_the_old_heading() -> None:
    sim = KinematicSim(control_period=0.5)
    sim.reset(poses=np.array([[1.0, 2.0, 0.3]]))
    state = sim.step(np.array([[0.2, 1.0]]))
    expected = [1.0 + 0.2 * math.cos(0.3) * 0.5, 2.0 + 0.2 * math.sin(0.3) * 0.5, 0.3 + 0.5]
    np.testing.assert_allclose(state.pose[0], expected)


def test_turn_and_wrap() -> None:
    sim = KinematicSim()
    sim.reset(poses=np.zeros((1, 3)))
    for _ in range(40):
        state = sim.step(np.array([[0.0, 1.0]]))
    assert state.pose[0, 2] == pytest.approx(4.0 - 2 * math.pi)
    assert -math.pi <= state.pose[0, 2] < math.pi


def test_limits_and_non_finite_commands() -> None:
    sim = KinematicSim(num_robots=3)
    sim.reset()
    state = sim.step(np.array([[5.0, -10.0], [np.nan, 1.0], [0.1, np.inf]]))
    np.testing.assert_allclose(state.twist, [[0.22, -2.84], [0.0, 0.0], [0.0, 0.0]])
    with pytest.raises(ValueError, match=r'shape \(3, 2\)'):
        sim.step(np.zeros((2, 2)))
    with pytest.raises(ValueError, match='poses'):
        sim.reset(poses=np.zeros((3, 2)))


def test_vectorised_equals_one_by_one() -> None:
    rng = np.random.default_rng(1)
    poses = rng.uniform(-1, 1, (8, 3))
    commands = rng.uniform(-0.3, 0.3, (20, 8, 2))
    batch = KinematicSim(num_robots=8)
    batch.reset(poses=poses)
    for cmd in commands:
        batch_state = batch.step(cmd)
    for i in range(8):
        single = KinematicSim()
        single.reset(poses=poses[i:i + 1])
        for cmd in commands:
            state = single.step(cmd[i:i + 1])
        np.testing.assert_allclose(state.pose[0], batch_state.pose[i], atol=1e-12)


def test_obstacle_world_collision_and_scan() -> None:
    sim = KinematicSim(num_robots=2, world='obstacle', lidar=True)
    state = sim.reset(poses=np.array([[0.0, 0.0, math.pi / 2], [1.0, 0.0, math.pi / 2]]))
    # Beam 0 looks along the heading (+y): the cylinder (r 0.1 at (0, 0.5)) from base_scan,
    # 0.032 m behind the axle.
    assert state.scan.shape == (2, 360)
    assert state.scan[0, 0] == pytest.approx(0.5 + 0.032 - 0.1)
    # From base_scan at (1, -0.032) heading +y the axis is 0.532 m ahead, 1.0 m to the left.
    bearing = math.degrees(math.atan2(1.0, 0.532))
    assert abs(int(np.argmin(state.scan[1])) - bearing) <= 1
    assert np.isinf(state.scan[0, 180])
    hits = []
    for _ in range(30):
        hits.append(sim.step(np.array([[0.2, 0.0], [0.2, 0.0]])).collision.copy())
    hits = np.array(hits)
    assert hits[:, 1].sum() == 0
    first = int(np.argmax(hits[:, 0]))
    # Contact when the 0.105 m footprint meets the 0.1 m cylinder: y = 0.5 - 0.205.
    assert first + 1 == math.ceil(round((0.5 - 0.205) / 0.02, 6))


def test_box_scan_and_noise() -> None:
    sim = KinematicSim(world='cluttered', lidar=True, lidar_noise_std=0.01, seed=3)
    scan = sim.reset(poses=np.array([[0.0, 0.0, 0.0]])).scan[0]
    # East wall inner face at x = 2.0, seen along beam 0 from base_scan at x = -0.032.
    assert scan[0] == pytest.approx(2.032, abs=0.05)
    assert np.isfinite(scan).all()
    again = KinematicSim(world='cluttered', lidar=True, lidar_noise_std=0.01, seed=3)
    np.testing.assert_array_equal(again.reset(poses=np.array([[0.0, 0.0, 0.0]])).scan[0], scan)
