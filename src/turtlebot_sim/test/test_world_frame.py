"""The world frame rule: obstacles keep their place relative to the robot's start."""
import math

import numpy as np
import pytest
from turtlebot_sim.bullet import BulletSim
from turtlebot_sim.kinematic import KinematicSim
from turtlebot_sim.worlds import load_world, place_world

HEADING_Y = (0.0, 0.0, math.pi / 2)       # most worlds' own start: origin, heading +y
GAZEBO_START = (0.0, 0.0, 0.0)            # the sim node's default: origin, heading +x


def test_the_worlds_own_start_pose_moves_nothing() -> None:
    for name in ('empty', 'obstacle', 'cluttered'):
        world = load_world(name)
        assert world.start_pose == pytest.approx(HEADING_Y)
        assert place_world(world, world.start_pose) is world   # bit for bit: training as before


def test_obstacles_follow_the_start_pose_rigidly() -> None:
    world = load_world('cluttered')
    start = (1.0, -2.0, 0.4)
    placed = place_world(world, start)
    assert placed.start_pose == start
    turn = start[2] - world.start_pose[2]
    for old, new in zip(world.obstacles, placed.obstacles):
        # Same position in the robot's start frame.
        local_old = _local(world.start_pose, old.position)
        local_new = _local(start, new.position)
        np.testing.assert_allclose(local_new, local_old, atol=1e-12)
        assert (new.kind, new.size, new.radius) == (old.kind, old.size, old.radius)
        if old.kind == 'box':
            assert new.yaw == pytest.approx(old.yaw + turn)


def _local(pose, xy):
    dx, dy = xy[0] - pose[0], xy[1] - pose[1]
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return (c * dx + s * dy, -s * dx + c * dy)


def test_the_cylinder_is_half_a_metre_ahead_from_either_start() -> None:
    placed = place_world(load_world('obstacle'), GAZEBO_START)
    np.testing.assert_allclose(placed.obstacles[0].position, (0.5, 0.0), atol=1e-12)
    for cls in (KinematicSim, BulletSim):
        scans = []
        for start in (HEADING_Y, GAZEBO_START):
            sim = cls(world='obstacle', lidar=True, lidar_noise_std=0.0, start_pose=start)
            scans.append(sim.reset().scan[0])
            sim.close()
        paper, gazebo = scans
        # Beam 0 points straight ahead: the cylinder's near face, 0.5 - 0.1 m from the
        # centre, seen from base_scan 0.032 m behind it.
        assert int(np.argmin(gazebo)) == 0 and gazebo[0] == pytest.approx(0.432, abs=1e-3)
        # The same scene (PyBullet's cylinder is a polygon: a rotation shifts it by < 1 mm).
        np.testing.assert_allclose(gazebo, paper, atol=1e-6 if cls is KinematicSim else 1e-3)


def test_the_obstacle_tasks_cylinder_is_half_a_metre_to_the_left_from_either_start() -> None:
    # The paper's task frame: the robot faces +x, the waypoints (x_w, 1) lie to its left, and
    # the cylinder stands half-way, on the straight line to (0, 1).
    world = load_world('paper_obstacle')
    assert world.start_pose == pytest.approx(GAZEBO_START)
    np.testing.assert_allclose(place_world(world, HEADING_Y).obstacles[0].position,
                               (-0.5, 0.0), atol=1e-12)
    for cls in (KinematicSim, BulletSim):
        scans = []
        for start in (GAZEBO_START, HEADING_Y):
            sim = cls(world='paper_obstacle', lidar=True, lidar_noise_std=0.0,
                      start_pose=start)
            scans.append(sim.reset().scan[0])
            sim.close()
        facing_x, facing_y = scans
        # From base_scan, 0.032 m behind the centre, the axis is 0.501 m away at 86.3 degrees
        # to the left: the near face of the 0.2 m cylinder reads 0.301 m there.
        assert int(np.argmin(facing_x)) in (86, 87)
        assert float(np.min(facing_x)) == pytest.approx(math.hypot(0.032, 0.5) - 0.2, abs=1e-3)
        # The same scene (PyBullet's cylinder is a polygon: a rotation shifts it by < 1 mm).
        np.testing.assert_allclose(facing_y, facing_x, atol=1e-6 if cls is KinematicSim else 1e-3)
