"""Sim node parameters and the cmd_vel checks, without a ROS graph."""
import math

import numpy as np
import pytest
from turtlebot_sim.node_config import check_command, draw_start_pose, SimNodeConfig
from turtlebot_sim.types import ConfigError

LIMITS = np.array([0.22, 2.84])


def test_defaults_and_realtime_period() -> None:
    cfg = SimNodeConfig()
    assert cfg.mode == 'realtime' and cfg.control_period == 0.1
    assert cfg.realtime_period == pytest.approx(1 / 30)


def test_defaults_are_gazebos_burger() -> None:
    # turtlebot3_gazebo + ros_gz_bridge (Jazzy): TwistStamped cmd_vel, start at the origin
    # facing +x, odom 30 Hz and scan 5 Hz; like turtlebot3_node / OpenCR, no command timeout.
    cfg = SimNodeConfig()
    assert cfg.cmd_vel_stamped is True
    assert cfg.start_pose == (0.0, 0.0, 0.0)
    assert cfg.cmd_timeout == 0.0
    assert (cfg.odom_rate, cfg.scan_rate) == (30.0, 5.0)
    assert (cfg.odom_frame, cfg.base_frame, cfg.scan_frame) == ('odom', 'base_footprint',
                                                                'base_scan')
    assert cfg.lidar_model == 'ideal' and cfg.publish_clock and cfg.publish_tf
    assert SimNodeConfig(cmd_timeout=0.5).cmd_timeout == 0.5   # a positive timeout still works


@pytest.mark.parametrize('kwargs, key', [
    ({'mode': 'fast'}, 'mode'),
    ({'control_period': 0.0}, 'control_period'),
    ({'cmd_timeout': -1.0}, 'cmd_timeout'),
    ({'cmd_timeout': math.inf}, 'cmd_timeout'),
    ({'lidar_model': 'lds04'}, 'lidar_model'),
    ({'cmd_vel_check_period': 0.0}, 'cmd_vel_check_period'),
    ({'lidar_noise_std': -0.1}, 'lidar_noise_std'),
    ({'start_pose': (0.0, 1.0)}, 'start_pose'),
    ({'start_randomization': (0.1, -0.1, 0.0)}, 'start_randomization'),
    ({'reject_factor': 0.5}, 'reject_factor'),
    ({'solver': 'magic'}, 'solver'),
    ({'world': ''}, 'world'),
])
def test_bad_parameters_name_the_key(kwargs, key) -> None:
    with pytest.raises(ConfigError, match=key):
        SimNodeConfig(**kwargs)


def test_command_checks() -> None:
    cmd, reason = check_command((0.1, 0.0, 0.0), (0.0, 0.0, -0.5), LIMITS, 10.0)
    np.testing.assert_allclose(cmd, [0.1, -0.5])
    assert reason is None
    cmd, reason = check_command((0.5, 0.0, 0.0), (0.0, 0.0, 5.0), LIMITS, 10.0)
    np.testing.assert_allclose(cmd, [0.22, 2.84])
    assert reason is None
    for linear, angular, text in (((math.nan, 0, 0), (0, 0, 0), 'linear.x is nan'),
                                  ((0, 0, 0), (0, 0, -math.inf), 'angular.z is -inf'),
                                  ((0, math.inf, 0), (0, 0, 0), 'linear.y is inf'),
                                  ((3.0, 0, 0), (0, 0, 0), 'linear.x = 3 m/s is absurd'),
                                  ((0, 0, 0), (0, 0, 100.0), 'angular.z = 100 rad/s is absurd')):
        cmd, reason = check_command(linear, angular, LIMITS, 10.0)
        np.testing.assert_array_equal(cmd, [0.0, 0.0])
        assert text in reason


def test_randomised_start_pose() -> None:
    start = (0.0, 0.0, math.pi / 2)
    np.testing.assert_array_equal(draw_start_pose(start, (0.1, 0.1, 0.3), None), start)
    rng = np.random.default_rng(0)
    poses = np.array([draw_start_pose(start, (0.1, 0.2, 0.3), rng) for _ in range(200)])
    offsets = poses - np.array(start)
    assert (np.abs(offsets) <= [0.1, 0.2, 0.3]).all()
    assert (offsets.std(axis=0) > [0.04, 0.08, 0.12]).all()
