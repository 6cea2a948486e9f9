"""Wheel odometry as gz's DiffDrive integrates it, against closed forms and the physics."""
import math

import numpy as np
import pytest
from turtlebot_sim.bullet import BulletSim
from turtlebot_sim.node_config import SimNodeConfig
from turtlebot_sim.types import ConfigError
from turtlebot_sim.wheel_odometry import WheelOdometry

R, L = 0.033, 0.160


def test_equal_wheel_turns_drive_straight_along_the_heading():
    odom = WheelOdometry(R, L)
    odom.reset((1.0, 2.0, math.pi / 2), (5.0, 7.0))
    pose = odom.update((5.0 + 10.0, 7.0 + 10.0), 0.5)     # 10 rad on each wheel
    np.testing.assert_allclose(pose, (1.0, 2.0 + 10.0 * R, math.pi / 2), atol=1e-12)
    assert odom.twist == pytest.approx((10.0 * R / 0.5, 0.0))


def test_unequal_turns_follow_the_exact_arc():
    odom = WheelOdometry(R, L)
    odom.reset((0.0, 0.0, 0.0), (0.0, 0.0))
    # Left 0.1 m, right 0.2 m: 0.15 m along an arc turning 0.625 rad.
    pose = odom.update((0.1 / R, 0.2 / R), 1.0)
    turn, radius = 0.1 / L, 0.15 / (0.1 / L)
    np.testing.assert_allclose(
        pose, (radius * math.sin(turn), radius * (1 - math.cos(turn)), turn), atol=1e-12)
    # The same arc in a hundred steps ends in the same place (exact integration).
    steps = WheelOdometry(R, L)
    steps.reset((0.0, 0.0, 0.0), (0.0, 0.0))
    for k in range(1, 101):
        steps.update((k * 0.001 / R, k * 0.002 / R), 0.01)
    np.testing.assert_allclose(steps.pose, pose, atol=1e-12)


def test_turning_on_the_spot_keeps_the_position():
    odom = WheelOdometry(R, L)
    odom.reset((0.5, -0.5, 3.0), (0.0, 0.0))
    x, y, yaw = odom.update((-1.0, 1.0), 0.2)
    assert (x, y) == pytest.approx((0.5, -0.5))
    assert yaw == pytest.approx(math.atan2(math.sin(3.0 + 2 * R / L), math.cos(3.0 + 2 * R / L)))


def test_wheel_odometry_follows_the_simulated_robot_on_a_flat_floor():
    sim = BulletSim(world='empty', start_pose=(0.0, 0.0, 0.0), lidar=False)
    try:
        state = sim.reset()
        odom = WheelOdometry(sim.robot.wheel_radius, sim.robot.wheel_separation)
        odom.reset(state.pose[0], sim.wheel_joint_states()[0])
        period = sim.substeps * sim.physics_timestep
        for k in range(90):
            command = (0.2, 1.0) if k < 60 else (0.15, -0.5)
            state = sim.step(np.array([command]))
            odom.update(sim.wheel_joint_states()[0], period)
        truth = state.pose[0]
        assert math.hypot(*(truth[:2] - odom.pose[:2])) < 0.03
        assert abs(math.atan2(math.sin(truth[2] - odom.pose[2]),
                              math.cos(truth[2] - odom.pose[2]))) < 0.05
        assert math.hypot(*truth[:2]) > 0.4                 # it did drive
    finally:
        sim.close()


def test_odom_source_is_checked_by_name():
    assert SimNodeConfig(odom_source='wheels').odom_source == 'wheels'
    with pytest.raises(ConfigError, match='odom_source must be one of ground_truth, wheels'):
        SimNodeConfig(odom_source='gps')
