"""The robot tasks against hand-computed values (no simulator, no ROS).

Also: bags become datasets through the task's observation function (demo_recorder's reader).
"""
import collections
import math

from demo_recorder.bagio import BagWriter, make_qos
from demo_recorder.reader import load_dataset
from geometry_msgs.msg import PoseStamped, Twist
from logo_agent.tasks import (
    dense_reward, load_task, load_task_config, relative_state, RobotTask, sector_minima,
    TaskConfig, TaskConfigError, track_error, wrap_angle,
)
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import LaserScan


START = (0.0, 0.0, math.pi / 2)


@pytest.mark.parametrize('angle, wrapped', [
    (0.5, 0.5), (3 * math.pi / 2, -math.pi / 2), (-3 * math.pi / 2, math.pi / 2),
    (math.pi, -math.pi), (7 * math.pi, -math.pi), (-math.pi, -math.pi),
    (2 * math.pi + 0.25, 0.25), (-20 * math.pi - 0.1, -0.1),
])
def test_wrap_angle_hand_values(angle, wrapped):
    assert float(wrap_angle(angle)) == pytest.approx(wrapped, abs=1e-12)


def test_wrap_angle_vectorised_stays_in_range():
    angles = np.linspace(-50.0, 50.0, 10001)
    out = wrap_angle(angles)
    assert np.all(out >= -math.pi) and np.all(out < math.pi)
    np.testing.assert_allclose(np.cos(out), np.cos(angles), atol=1e-9)
    np.testing.assert_allclose(np.sin(out), np.sin(angles), atol=1e-9)


def test_a_float_wraps_bit_for_bit_as_an_array_does():
    """The scalar path (Python's %) gives numpy's bits, signed zeros and edges included."""
    rng = np.random.default_rng(0)
    angles = np.concatenate([rng.normal(0.0, 5.0, 20000), rng.normal(0.0, 1e4, 2000), [
        0.0, -0.0, math.pi, -math.pi, 3 * math.pi, 2 * math.pi, 1e-300, -1e-300,
        np.nextafter(math.pi, 0.0), np.nextafter(-math.pi, 0.0)]])
    one_by_one = np.array([wrap_angle(float(a)) for a in angles])
    assert one_by_one.view(np.int64).tolist() == wrap_angle(angles).view(np.int64).tolist()
    assert isinstance(wrap_angle(1.0), np.float64)


def test_relative_state_at_start():
    # Waypoint (1, 1) from the origin: theta_w = pi/4, heading pi/2 -> error +pi/4.
    s = relative_state(START, (1.0, 1.0), boundary=2.0)
    np.testing.assert_allclose(s, [-0.5, -0.5, math.pi / 4], atol=1e-6)
    assert s.dtype == np.float32
    # Waypoint straight ahead: zero heading error.
    np.testing.assert_allclose(relative_state(START, (0.0, 1.0), 2.0), [0.0, -0.5, 0.0],
                               atol=1e-7)


def test_track_error_is_the_papers_d_t():
    # d = (dx^2 + dy^2) sin^2(e) + |dx| + |dy| = 2 * 0.5 + 1 + 1 = 3 for dx = dy = -1, e = pi/4.
    assert track_error(-1.0, -1.0, math.pi / 4) == pytest.approx(3.0)
    assert track_error(0.0, -1.0, 0.0) == pytest.approx(1.0)


def test_dense_reward_hand_values():
    # Shaped case: -0.166 * 3 - 0.3184 * pi/4.
    assert dense_reward(START, (1.0, 1.0), 2.0, 0.05) == pytest.approx(
        -0.498 - 0.3184 * math.pi / 4, abs=1e-12)
    # Straight ahead, 1 m: -0.166 * 1.
    assert dense_reward(START, (0.0, 1.0), 2.0, 0.05) == pytest.approx(-0.166)
    # The heading error wraps: theta = -3.0, theta_w = pi -> |e| = 2 pi - pi - 3 = 0.14159...
    # d = sin^2(0.14159) + 1 = 1.019915; r = -0.166 d - 0.3184 * 0.141593 = -0.214389.
    assert dense_reward((0.0, 0.0, -3.0), (-1.0, 0.0), 2.0, 0.05) == pytest.approx(
        -0.214389, abs=1e-6)
    # Reached (both axes within 5 cm) beats everything: +10.
    assert dense_reward((0.97, 1.04, 0.0), (1.0, 1.0), 2.0, 0.05) == 10.0
    # Just outside the tolerance on one axis: shaped, negative.
    assert dense_reward((0.97, 1.06, 0.0), (1.0, 1.0), 2.0, 0.05) < 0
    # Boundary: |x| >= G or |y| >= G gives -1.
    assert dense_reward((2.0, 0.5, 0.0), (1.0, 1.0), 2.0, 0.05) == -1.0
    assert dense_reward((0.0, -2.5, 0.0), (1.0, 1.0), 2.0, 0.05) == -1.0


def test_waypoint_task_outcomes_and_termination():
    task = load_task('waypoint')
    assert task.config.max_steps == 200
    out = task.evaluate((0.99, 1.02, 0.3), (1.0, 1.0), steps=40)
    assert out.reached and out.terminated and not out.truncated
    assert (out.dense_reward, out.sparse_reward) == (10.0, 1.0)
    out = task.evaluate((-2.01, 0.0, 0.0), (1.0, 1.0), steps=40)
    assert out.out_of_bounds and out.terminated
    assert (out.dense_reward, out.sparse_reward) == (-1.0, 0.0)
    out = task.evaluate(START, (0.0, 1.0), steps=199)
    assert not out.terminated and not out.truncated and out.sparse_reward == 0.0
    assert out.dense_reward == pytest.approx(-0.166)
    out = task.evaluate(START, (0.0, 1.0), steps=200)
    assert out.truncated and not out.terminated
    # The empty-world task has nothing to collide with: the flag is ignored.
    assert not task.evaluate(START, (0.0, 1.0), 3, collided=True).terminated


def test_obstacle_task_collision_ends_with_minus_one():
    task = load_task('obstacle')
    out = task.evaluate((0.0, 0.5, 1.0), (1.0, 1.0), steps=10, collided=True)
    assert out.collided and out.terminated and not out.reached
    assert out.dense_reward == -1.0 and out.sparse_reward == -1.0
    # A collision on the goal is still a collision.
    out = task.evaluate((1.0, 1.0, 1.0), (1.0, 1.0), steps=10, collided=True)
    assert out.collided and not out.reached and out.sparse_reward == -1.0


def test_sector_minima_hand_values():
    scan = np.full(360, np.inf)
    scan[10] = 1.0     # sector 0: [-30, 30) degrees, straight ahead
    scan[350] = 0.3    # also sector 0 (-10 degrees)
    scan[45] = 0.5     # sector 1: [30, 90)
    scan[200] = np.nan  # sector 3: ignored
    scan[269] = 5.0    # sector 4: [210, 270), beyond range_max -> 3.5
    scan[270] = 2.0    # sector 5: [270, 330)
    np.testing.assert_allclose(sector_minima(scan, 6, 3.5), [0.3, 0.5, 3.5, 3.5, 3.5, 2.0])
    # Boundaries are half-open: beam 30 is sector 1, beam 29 sector 0.
    edge = np.full(360, 3.0)
    edge[29], edge[30] = 1.0, 2.0
    np.testing.assert_allclose(sector_minima(edge, 6, 3.5)[:2], [1.0, 2.0])
    # A sector that saw nothing (NaN: LDS-02's empty bins) reads the maximum range.
    bad = np.full(360, 1.0)
    bad[90:150] = np.nan
    np.testing.assert_array_equal(sector_minima(bad, 6, 3.5), [1.0, 1.0, 3.5, 1.0, 1.0, 1.0])
    # Too few beams to cover every sector: unusable as a whole.
    with pytest.raises(ValueError, match='sector 0 .* holds 5 beam'):
        sector_minima(np.ones(30), 6, 3.5)


def test_obstacle_observation_is_state_plus_sectors():
    task = load_task('obstacle')
    scan = np.full(360, np.inf)
    scan[0] = 0.4
    obs = task.observe(START, (0.0, 1.0), scan)
    assert obs.shape == (9,) and obs.dtype == np.float32
    np.testing.assert_allclose(obs, [0, -0.5, 0, 0.4, 3.5, 3.5, 3.5, 3.5, 3.5], atol=1e-6)
    assert task.config.observation_names[3] == 'lidar_sector_min_0'
    with pytest.raises(ValueError, match='needs a lidar scan'):
        task.observe(START, (0.0, 1.0), None)


def test_scan_collision_proxy():
    task = load_task('obstacle')
    scan = np.full(360, np.inf)
    assert not task.collision_from_scan(scan)
    scan[5] = 0.14
    assert task.collision_from_scan(scan)
    scan[5] = np.nan
    assert not task.collision_from_scan(scan)
    scan[7] = -np.inf  # REP-117: too close
    assert task.collision_from_scan(scan)


def test_task_frame_follows_the_start_pose():
    task = load_task('waypoint')
    # Robot reset at (1, 2) heading +y: 1 m ahead of it is task-frame (1, 0) heading +x.
    pose = task.to_task_frame((1.0, 3.0, math.pi / 2), start_pose=(1.0, 2.0, math.pi / 2))
    np.testing.assert_allclose(pose, [1.0, 0.0, 0.0], atol=1e-12)
    at_origin = (0.0, 0.0, 0.0)
    np.testing.assert_allclose(task.to_task_frame((0.3, 0.4, 1.0), at_origin), [0.3, 0.4, 1.0])


@pytest.mark.parametrize('name', ['waypoint', 'obstacle'])
def test_the_shipped_tasks_put_the_waypoints_to_the_robots_left_as_the_paper_does(name):
    cfg = load_task(name).config
    assert tuple(cfg.start_pose) == (0.0, 0.0, 0.0)   # Gazebo's spawn: the origin facing +x
    centre, half = cfg.waypoint_cone
    assert centre == pytest.approx(math.pi / 2) and half == pytest.approx(math.pi / 4)
    rng = np.random.default_rng(1)
    task = load_task(name)
    bearings = [math.atan2(w[1], w[0]) for w in (task.sample_waypoint(rng) for _ in range(500))]
    assert min(bearings) >= math.pi / 4 - 1e-9 and max(bearings) <= 3 * math.pi / 4 + 1e-9
    assert np.mean(np.array(bearings) > math.pi / 2) == pytest.approx(0.5, abs=0.06)  # behind


def test_the_cone_follows_the_start_heading():
    ahead = load_task('waypoint', {'start_pose': [0.0, 0.0, math.pi / 2]}).config
    centre, half = ahead.waypoint_cone
    assert centre == pytest.approx(0.0, abs=1e-12) and half == pytest.approx(math.pi / 4)
    narrow = load_task('waypoint', {'waypoint_x_range': [0.0, 1.0]}).config
    centre, half = narrow.waypoint_cone   # bearings 45..90 degrees: centre at x_w = 0.5
    assert centre == pytest.approx(math.atan2(1.0, 0.5))
    assert half == pytest.approx(math.pi / 2 - math.atan2(1.0, 0.5))


def test_the_anchor_keeps_a_goal_inside_the_cone_and_turns_to_one_outside():
    task = load_task('waypoint')
    start = np.array([1.0, 2.0, 0.3])
    left = (1.0 + math.cos(0.3 + 2.0), 2.0 + math.sin(0.3 + 2.0))   # 115 degrees to the left
    np.testing.assert_allclose(task.anchor(start, left), start)
    ahead = (1.0 + math.cos(0.3), 2.0 + math.sin(0.3))                # straight ahead: outside
    anchor = task.anchor(start, ahead)
    np.testing.assert_allclose(anchor, [1.0, 2.0, 0.3 - math.pi / 2])
    # In the anchored frame the goal lies at the cone's centre: 1 m to the left, (0, 1).
    np.testing.assert_allclose(task.to_task_frame((*ahead, 0.0), anchor)[:2], [0.0, 1.0],
                               atol=1e-12)


def test_waypoints_are_drawn_per_the_paper():
    task = load_task('waypoint')
    rng = np.random.default_rng(0)
    wps = np.array([task.sample_waypoint(rng) for _ in range(2000)])
    assert np.all(wps[:, 1] == 1.0)
    assert wps[:, 0].min() >= -1.0 and wps[:, 0].max() <= 1.0
    assert wps[:, 0].min() < -0.95 and wps[:, 0].max() > 0.95


Sample = collections.namedtuple('Sample', 'time pose twist scan goal command')


def test_observation_from_aligned_sample():
    task = load_task('obstacle')
    scan = np.full(360, 2.0)
    sample = Sample(0.0, np.array(START), np.zeros(2), scan, np.array([0.0, 1.0, 0.0]),
                    np.zeros(2))
    np.testing.assert_allclose(task.observation_from_sample(sample),
                               [0, -0.5, 0, 2, 2, 2, 2, 2, 2], atol=1e-6)
    assert task.observation_from_sample(sample._replace(goal=None)) is None
    assert task.observation_from_sample(sample._replace(scan=None)) is None
    waypoint = load_task('waypoint')
    assert waypoint.observation_from_sample(sample._replace(scan=None)).shape == (3,)
    nan_pose = sample._replace(pose=np.array([np.nan, 0.0, 0.0]))
    assert waypoint.observation_from_sample(nan_pose) is None


def test_config_files_load_and_bad_input_names_the_key(tmp_path):
    for name, dim in (('waypoint', 3), ('obstacle', 9)):
        cfg = load_task_config(name)
        assert cfg.observation_dim == dim and cfg.action_table.shape == (15, 2)
        assert np.all(np.abs(cfg.action_table[:, 0]) <= 0.22)
        assert np.all(np.abs(cfg.action_table[:, 1]) <= 2.84)
        assert len({tuple(row) for row in cfg.actions}) == 15
    bad = tmp_path / 'bad.yaml'
    bad.write_text('task:\n  name: waypoint\n  actions: [[0.0, 0.0], [0.5, 0.0]]\n')
    with pytest.raises(TaskConfigError, match=r'bad\.yaml: task\.actions: .*Burger'):
        load_task_config(str(bad))
    bad.write_text('task:\n  name: waypoint\n  boundry: 3\n  actions: [[0, 0], [0.1, 0]]\n')
    with pytest.raises(TaskConfigError, match='unknown key task.boundry'):
        load_task_config(str(bad))
    with pytest.raises(TaskConfigError, match='not found'):
        load_task_config('no_such_task')
    with pytest.raises(TaskConfigError, match='task.boundary'):
        TaskConfig(name='waypoint', actions=((0, 0), (0.1, 0)), boundary=0.5)
    assert isinstance(load_task('waypoint'), RobotTask)


def odom(x, y, yaw):
    msg = Odometry()
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(
        yaw / 2)
    return msg


def goal(x, y):
    msg = PoseStamped()
    msg.pose.position.x, msg.pose.position.y = x, y
    msg.pose.orientation.w = 1.0
    return msg


def cmd(v, w):
    msg = Twist()
    msg.linear.x, msg.angular.z = v, w
    return msg


def scan(value):
    msg = LaserScan()
    msg.angle_increment = 2 * math.pi / 360
    msg.range_max = 3.5
    msg.ranges = [value] * 360
    return msg


TYPES = {Odometry: 'nav_msgs/msg/Odometry', PoseStamped: 'geometry_msgs/msg/PoseStamped',
         Twist: 'geometry_msgs/msg/Twist', LaserScan: 'sensor_msgs/msg/LaserScan'}


def write(path, events):
    writer = BagWriter(path)
    for t, topic, msg in events:
        if not writer.has_topic(topic):
            writer.add_topic(topic, TYPES[type(msg)], [make_qos()])
        writer.write(topic, int(t * 1e9), serialize_message(msg))
    writer.close()


def test_obstacle_bag_to_dataset_with_censoring(tmp_path):
    bag = tmp_path / 'demo'
    write(bag, [
        (0.00, '/odom', odom(0.0, 0.0, math.pi / 2)),
        (0.05, '/cmd_vel', cmd(0.22, 0.0)),          # no goal yet: skipped
        (0.06, '/goal_pose', goal(0.0, 1.0)),
        (0.07, '/scan', scan(2.0)),
        (0.10, '/cmd_vel', cmd(0.22, 0.0)),          # row 12
        (0.20, '/odom', odom(0.0, 0.022, math.pi / 2)),
        (0.30, '/cmd_vel', cmd(0.11, 0.7)),          # nearest row (0.11, 0.75): 8
    ])
    task = load_task('obstacle')
    full = load_dataset(bag, task.observation_from_sample, task.config.action_table)
    np.testing.assert_allclose(full.observations, [
        [0.0, -0.5, 0.0, 2, 2, 2, 2, 2, 2],
        [0.0, -0.489, 0.0, 2, 2, 2, 2, 2, 2]], atol=1e-5)
    assert full.actions.tolist() == [12, 8]
    censored = load_dataset(bag, task.observation_from_sample, task.config.action_table,
                            projection=[0, 1, 2])
    assert censored.observations.shape == (2, 3)
    np.testing.assert_allclose(censored.observations, full.observations[:, :3])
