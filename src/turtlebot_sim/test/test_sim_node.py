"""The sim node across processes: real ``sim`` executables driven from this process by rclpy.

Three sims run side by side for the ``graph`` tests, each under its own namespace:
``/ls_empty`` (lockstep, empty world, owns /clock, plain Twist on cmd_vel), ``/ls_obst``
(lockstep, obstacle world, lidar noise off, plain Twist) and ``/rt`` (realtime, empty world,
TwistStamped, a 0.5 s command timeout). The ``dropin`` tests start sims with no parameters
(or only a lidar model and a world) and talk to them as Gazebo's clients do.
"""
import math
import os
from pathlib import Path
import subprocess
import sys
import time
from typing import Any, Callable, List

from demo_recorder.node_skeleton import EndpointNames, NAME_GRACE
from demo_recorder.reader import yaw_from_quaternion
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, LaserScan
from std_msgs.msg import Bool
from std_srvs.srv import Empty
from turtlebot_sim.kinematic import KinematicSim


pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[3]
EXECUTABLE = ROOT / 'install' / 'turtlebot_sim' / 'lib' / 'turtlebot_sim' / 'sim'
PERIOD_NS = 100_000_000


def sim_command() -> List[str]:
    """Return the installed executable (what ``ros2 run`` starts), else the module."""
    if EXECUTABLE.exists():
        return [str(EXECUTABLE)]
    return [sys.executable, '-m', 'turtlebot_sim.sim_node']


class SimProcess:
    """A ``sim`` node in its own process, stderr captured to a file."""

    def __init__(self, tmp: Path, namespace: str, domain: int = None, **params) -> None:
        self.log_path = tmp / ('%s.log' % namespace.strip('/'))
        args = sim_command() + ['--ros-args', '-r', '__ns:=' + namespace,
                                '--log-level', 'info']
        for key, value in params.items():
            text = str(value).lower() if isinstance(value, bool) else str(value)
            args += ['-p', '%s:=%s' % (key, text)]
        env = dict(os.environ, RCUTILS_LOGGING_BUFFERED_STREAM='0', PYTHONUNBUFFERED='1')
        if domain is not None:
            env['ROS_DOMAIN_ID'] = str(domain)
        self._log = open(self.log_path, 'w')
        self.proc = subprocess.Popen(args, stdout=self._log, stderr=subprocess.STDOUT, env=env)

    def log(self) -> str:
        return self.log_path.read_text()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def yaw_of(odom: Odometry) -> float:
    q = odom.pose.pose.orientation
    return yaw_from_quaternion(q.x, q.y, q.z, q.w)


def pose_of(odom: Odometry) -> np.ndarray:
    return np.array([odom.pose.pose.position.x, odom.pose.pose.position.y, yaw_of(odom)])


class Spinner:
    """Spins ``self.executor`` (set by the subclass) until a condition holds or time is up."""

    executor: Any

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)


class Robot(Spinner):
    """Client side of one namespaced sim: cmd_vel out; odom, scan, collision, /clock in."""

    def __init__(self, node, executor, namespace: str, stamped: bool = False) -> None:
        self.node, self.executor, self.stamped = node, executor, stamped
        self.cmd_pub = node.create_publisher(TwistStamped if stamped else Twist,
                                             namespace + '/cmd_vel', 10)
        self.odoms: List[Odometry] = []
        self.scans: List[LaserScan] = []
        self.collisions: List[bool] = []
        node.create_subscription(Odometry, namespace + '/odom', self.odoms.append,
                                 qos_profile_sensor_data)
        node.create_subscription(LaserScan, namespace + '/scan', self.scans.append,
                                 qos_profile_sensor_data)
        node.create_subscription(Bool, namespace + '/collision',
                                 lambda m: self.collisions.append(m.data), 10)
        self.imus: List[Imu] = []
        node.create_subscription(Imu, namespace + '/imu', self.imus.append, 10)
        self.reset_client = node.create_client(Empty, namespace + '/reset_simulation')
        self.last_stamp = -1

    @property
    def odom(self) -> Odometry:
        return self.odoms[-1]

    def wait_newer_odom(self, timeout: float = 10.0) -> Odometry:
        assert self.spin_until(lambda: bool(self.odoms) and stamp_ns(self.odom) > self.last_stamp,
                               timeout), 'no newer odom within %.1f s' % timeout
        self.last_stamp = stamp_ns(self.odom)
        return self.odom

    def send(self, v: float, omega: float) -> None:
        twist = Twist()
        twist.linear.x = float(v)
        twist.angular.z = float(omega)
        if self.stamped:
            msg = TwistStamped()
            msg.header.stamp = self.node.get_clock().now().to_msg()
            msg.twist = twist
            self.cmd_pub.publish(msg)
        else:
            self.cmd_pub.publish(twist)

    def step(self, v: float, omega: float) -> Odometry:
        """Lockstep: one command, then the odom one period later."""
        self.send(v, omega)
        return self.wait_newer_odom()

    def reset(self) -> Odometry:
        assert self.reset_client.wait_for_service(timeout_sec=10.0)
        future = self.reset_client.call_async(Empty.Request())
        assert self.spin_until(future.done), 'reset_simulation did not answer'
        return self.wait_newer_odom()

    def wait_ready(self) -> None:
        assert self.spin_until(lambda: self.cmd_pub.get_subscription_count() > 0, 20.0), \
            'the sim never subscribed cmd_vel'
        assert self.reset_client.wait_for_service(timeout_sec=20.0)


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('sim_node')
    procs = [
        SimProcess(tmp, '/ls_empty', mode='lockstep', world='empty', cmd_vel_stamped=False),
        SimProcess(tmp, '/ls_obst', mode='lockstep', world='obstacle', lidar_noise_std=0.0,
                   publish_clock=False, cmd_vel_stamped=False),
        SimProcess(tmp, '/rt', mode='realtime', world='empty', cmd_vel_stamped=True,
                   cmd_timeout=0.5, publish_clock=False),
    ]
    rclpy.init()
    node = rclpy.create_node('sim_node_test_client')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    clocks: List[Clock] = []
    node.create_subscription(Clock, '/clock', clocks.append, 10)
    robots = {
        'empty': Robot(node, executor, '/ls_empty'),
        'obst': Robot(node, executor, '/ls_obst'),
        'rt': Robot(node, executor, '/rt', stamped=True),
    }
    try:
        for name, robot in robots.items():
            robot.wait_ready()
        yield robots, clocks, procs
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        for proc in procs:
            proc.stop()


def drive(robot: Robot, v: float, omega: float, steps: int, settle: int = 5) -> Odometry:
    for _ in range(steps):
        robot.step(v, omega)
    for _ in range(settle):
        odom = robot.step(0.0, 0.0)
    return odom if settle else robot.odom


def test_lockstep_drive_one_metre(graph) -> None:
    robot = graph[0]['empty']
    start = pose_of(robot.reset())
    np.testing.assert_allclose(start, [0.0, 0.0, 0.0], atol=1e-4)   # like Gazebo: facing +x
    end = pose_of(drive(robot, 0.2, 0.0, 50))      # 5 s of 0.2 m/s, then stop
    heading = np.array([math.cos(start[2]), math.sin(start[2])])
    along = float((end[:2] - start[:2]) @ heading)
    delta = end[:2] - start[:2]
    across = float(heading[0] * delta[1] - heading[1] * delta[0])
    assert along == pytest.approx(1.0, rel=0.05)
    assert abs(across) < 0.05


def test_lockstep_turn_pi(graph) -> None:
    robot = graph[0]['empty']
    start = pose_of(robot.reset())
    end = pose_of(drive(robot, 0.0, 1.0, 31))      # 1 rad/s for 3.1 s ~ pi s
    turned = (end[2] - start[2]) % (2 * math.pi)
    assert turned == pytest.approx(math.pi, rel=0.05)
    assert turned == pytest.approx(3.1, rel=0.05)


def test_lockstep_commands_clamped(graph) -> None:
    robot = graph[0]['empty']
    robot.reset()
    odom = drive(robot, 1.0, 0.0, 10, settle=0)
    assert odom.twist.twist.linear.x == pytest.approx(0.22, rel=0.03)
    odom = drive(robot, 0.0, 8.0, 10, settle=0)
    assert odom.twist.twist.angular.z == pytest.approx(2.84, rel=0.03)
    odom = drive(robot, -1.0, 0.0, 10, settle=0)    # beyond the limit, not absurd
    assert odom.twist.twist.linear.x == pytest.approx(-0.22, rel=0.03)
    odom = drive(robot, 0.0, -20.0, 10, settle=0)
    assert odom.twist.twist.angular.z == pytest.approx(-2.84, rel=0.03)
    # (1.0, 1.0) is clamped to (0.22, 1.0), whose outer wheel would need 9.1 rad/s: both are
    # scaled down to the 6.9 rad/s wheel limit, keeping the curvature v / omega = 0.22 m.
    odom = drive(robot, 1.0, 1.0, 10, settle=0)
    v, omega = odom.twist.twist.linear.x, odom.twist.twist.angular.z
    assert v == pytest.approx(0.22 * 6.9 / 9.09, rel=0.05)
    assert v / omega == pytest.approx(0.22, rel=0.05)


def test_lockstep_exactly_one_period_per_command(graph) -> None:
    robots, clocks, _ = graph
    robot = robots['empty']
    first = stamp_ns(robot.reset())
    for i in range(1, 6):
        assert stamp_ns(robot.step(0.1, 0.0)) == first + i * PERIOD_NS
    # Five commands back to back: five periods, no more, each odom followed by its scan.
    base = robot.last_stamp
    count = len(robot.odoms)
    for _ in range(5):
        robot.send(0.1, 0.0)
    assert robot.spin_until(lambda: stamp_ns(robot.odom) == base + 5 * PERIOD_NS)
    robot.spin_for(0.5)
    new = sorted({stamp_ns(m) for m in robot.odoms[count:]})
    assert new == [base + k * PERIOD_NS for k in range(1, 6)]
    assert stamp_ns(robot.scans[-1]) == base + 5 * PERIOD_NS
    assert len(robot.scans[-1].ranges) == 360
    # This sim owns /clock: its latest clock is the latest odom stamp.
    assert robot.spin_until(lambda: bool(clocks) and
                            clocks[-1].clock.sec * 10**9 + clocks[-1].clock.nanosec
                            == base + 5 * PERIOD_NS)
    robot.last_stamp = base + 5 * PERIOD_NS


def test_reset_restores_start_pose(graph) -> None:
    robot = graph[0]['empty']
    robot.reset()
    moved = pose_of(drive(robot, 0.2, 1.5, 15, settle=0))
    assert np.linalg.norm(moved[:2]) > 0.1
    before = robot.last_stamp
    odom = robot.reset()
    assert stamp_ns(odom) > before        # sim time stays monotonic across resets
    np.testing.assert_allclose(pose_of(odom), [0.0, 0.0, 0.0], atol=1e-4)
    assert odom.twist.twist.linear.x == 0.0 and odom.twist.twist.angular.z == 0.0
    assert odom.header.frame_id == 'odom' and odom.child_frame_id == 'base_footprint'
    # The reset is a teleport, not a braking: the imu at the reset stamp reads no
    # deceleration from the 0.2 m/s before it (that would be -2 m/s^2 at 10 Hz).
    assert robot.spin_until(lambda: any(stamp_ns(m) == stamp_ns(odom) for m in robot.imus))
    imu = next(m for m in robot.imus if stamp_ns(m) == stamp_ns(odom))
    assert abs(imu.linear_acceleration.x) < 0.1


def test_obstacle_bearing_and_range(graph) -> None:
    robot = graph[0]['obst']
    robot.reset()
    # The same world seen from the same start (the node's default, facing +x).
    kin = KinematicSim(world='obstacle', lidar=True, start_pose=(0.0, 0.0, 0.0))
    for v, omega, steps in ((0.0, 0.0, 1), (0.0, 1.2, 8), (-0.15, 0.0, 6), (0.1, -0.8, 5)):
        odom = drive(robot, v, omega, steps, settle=2)
        assert robot.spin_until(lambda: stamp_ns(robot.scans[-1]) == stamp_ns(odom))
        msg = robot.scans[-1]
        scan = np.array(msg.ranges)
        assert msg.header.frame_id == 'base_scan' and len(scan) == 360
        assert (msg.angle_min, msg.range_min, msg.range_max) == pytest.approx((0.0, 0.12, 3.5))
        assert msg.angle_increment == pytest.approx(math.pi / 180)
        exact = kin.reset(poses=pose_of(odom)[None]).scan[0]
        assert abs(int(np.argmin(scan)) - int(np.argmin(exact))) <= 1      # bearing
        assert float(scan.min()) == pytest.approx(float(exact.min()), abs=0.03)   # range
        both = np.isfinite(scan) & np.isfinite(exact)
        np.testing.assert_allclose(scan[both], exact[both], atol=0.03)
        assert np.isinf(scan).sum() > 300          # everything else is out of range


def test_collision_reported(graph) -> None:
    robot = graph[0]['obst']
    robot.reset()
    robot.collisions.clear()
    drive(robot, 0.2, 0.0, 5, settle=0)
    assert not any(robot.collisions)
    drive(robot, 0.2, 0.0, 25, settle=0)
    assert robot.spin_until(lambda: any(robot.collisions), 2.0)
    # Blocked by the cylinder, 0.5 m straight ahead of the start (facing +x).
    assert robot.odom.pose.pose.position.x < 0.5 - 0.1
    assert abs(robot.odom.pose.pose.position.y) < 0.05
    robot.reset()


def test_bad_commands_rejected_with_reason(graph) -> None:
    robots, _, procs = graph
    robot, log = robots['empty'], procs[0]
    robot.reset()
    drive(robot, 0.2, 0.0, 5, settle=0)
    before = robot.last_stamp
    cases = ((float('nan'), 0.0, 'linear.x is nan'), (0.1, float('inf'), 'angular.z is inf'),
             (1e6, 0.0, 'absurd'))
    speeds = []
    for v, omega, reason in cases:
        speeds.append(abs(robot.step(v, omega).twist.twist.linear.x))
        deadline = time.monotonic() + 3.0
        while reason not in log.log() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert reason in log.log()
        time.sleep(1.0)      # the warning is throttled to one per second
    # The robot stops: it brakes from 0.2 m/s during the first period (mean ~0.1 m/s), then
    # stands still.
    assert speeds[0] < 0.15 and max(speeds[1:]) < 0.01
    assert robot.last_stamp == before + 3 * PERIOD_NS   # each still advanced one period
    assert 'cmd_vel rejected' in log.log()


def test_realtime_stops_after_command_timeout(graph) -> None:
    robot = graph[0]['rt']
    # The pacing check below compares sim time with the wall clock from wall0, so its first
    # stamp must come from an odom the sim made after wall0: wall0 is read before the reset,
    # and after it the newest odom of 0.2 s of spinning is one the sim made after the reset
    # (an odom received first may have been made before wall0 and waited in a queue: on a
    # loaded machine for 0.1 s and more).
    wall0 = time.monotonic()
    robot.reset()
    robot.spin_for(0.2)
    start, stamp0 = pose_of(robot.odom), stamp_ns(robot.odom)
    count, scans = len(robot.odoms), len(robot.scans)
    t_end = time.monotonic() + 1.5
    while time.monotonic() < t_end:
        robot.send(0.2, 0.0)
        robot.spin_for(0.1)
    moving = robot.odom
    assert moving.twist.twist.linear.x == pytest.approx(0.2, rel=0.05)
    odoms, scans = len(robot.odoms) - count, len(robot.scans) - scans
    assert odoms > 10 and 0 < scans < odoms     # odom at 30 Hz, scan at 5 Hz
    robot.spin_for(0.5 + 0.6)                 # cmd_timeout 0.5 s, plus margin
    stopped = pose_of(robot.odom)
    assert abs(robot.odom.twist.twist.linear.x) < 0.005
    robot.spin_for(0.4)
    assert np.linalg.norm(pose_of(robot.odom)[:2] - stopped[:2]) < 0.002
    assert np.linalg.norm(stopped[:2] - start[:2]) > 0.15
    # Paced by the wall clock: sim time never runs ahead of it (a loaded machine may lag).
    sim_elapsed = (stamp_ns(robot.odom) - stamp0) * 1e-9
    assert 0.5 < sim_elapsed <= time.monotonic() - wall0 + 0.1


def test_two_namespaced_sims_without_cross_talk(graph) -> None:
    robots = graph[0]
    a, b = robots['empty'], robots['obst']
    a.reset()
    b.reset()
    b_stamp, b_pose = b.last_stamp, pose_of(b.odom)
    drive(a, 0.2, 0.5, 10, settle=0)
    b.spin_for(0.3)
    assert stamp_ns(b.odom) == b_stamp                        # b did not advance
    np.testing.assert_allclose(pose_of(b.odom), b_pose, atol=1e-9)
    a_stamp = a.last_stamp
    b.step(-0.1, 0.0)
    assert b.last_stamp == b_stamp + PERIOD_NS
    a.spin_for(0.3)
    assert stamp_ns(a.odom) == a_stamp


def run_cli(*args: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run(sim_command() + list(args), capture_output=True, text=True,
                          timeout=timeout)


def test_help_and_bad_parameters(tmp_path) -> None:
    result = run_cli('--help')
    assert result.returncode == 0 and 'reset_simulation' in result.stdout
    bad = tmp_path / 'bad_world.yaml'
    bad.write_text('obstacles:\n  - {type: cylinder, position: [0, 1], radius: 0, height: 1}\n')
    result = run_cli('--ros-args', '-p', 'world:=%s' % bad)
    assert result.returncode == 2
    assert str(bad) in result.stderr and 'obstacles[0].radius' in result.stderr
    assert 'Traceback' not in result.stderr
    result = run_cli('--ros-args', '-p', 'mode:=turbo')
    assert result.returncode == 2 and 'mode must be one of' in result.stderr


def test_shipped_params_file_starts(tmp_path) -> None:
    # The shipped file, with two values changed to see that it is applied.
    text = (ROOT / 'config' / 'sim.yaml').read_text()
    assert 'mode: realtime' in text and 'world: empty' in text
    params = tmp_path / 'sim.yaml'
    params.write_text(text.replace('mode: realtime', 'mode: lockstep')
                      .replace('world: empty', 'world: cluttered'))
    # `turtlebot_sim:` keys match the node at the root namespace (use `/**/turtlebot_sim:` to
    # match it under any namespace); clock off so the module's sims keep the only /clock.
    args = sim_command() + ['--ros-args', '--params-file', str(params),
                            '-p', 'publish_clock:=false']
    with open(tmp_path / 'params.log', 'w') as log:
        child = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT,
                                 env=dict(os.environ, RCUTILS_LOGGING_BUFFERED_STREAM='0'))
        try:
            deadline = time.monotonic() + 20
            while 'sim ready' not in (tmp_path / 'params.log').read_text():
                assert child.poll() is None, (tmp_path / 'params.log').read_text()
                assert time.monotonic() < deadline, 'the sim did not start'
                time.sleep(0.1)
        finally:
            child.terminate()
            child.wait(timeout=10)
    text = (tmp_path / 'params.log').read_text()
    assert 'mode lockstep, world cluttered, step 0.1 s (6 x 0.01667 s physics)' in text
    assert 'cmd_vel TwistStamped, start (0, 0, 0), cmd_timeout none (hold)' in text


# -- a drop-in for Gazebo's TurtleBot3 Burger: no parameters ---------------------------------

@pytest.fixture(scope='module')
def dropin(tmp_path_factory):
    """``sim`` with no parameters (only the namespace), and two with a lidar model.

    The client is built as Gazebo's clients are: default QoS (reliable, depth 10) on odom and
    scan (the DQN env's odom, RViz's displays), SensorDataQoS on joint_states
    (robot_state_publisher), transient local depth 1 on robot_description, a TwistStamped
    publisher with depth 10 (teleop, Nav2 with enable_stamped_cmd_vel).
    """
    tmp = tmp_path_factory.mktemp('dropin')
    procs = {'default': SimProcess(tmp, '/dropin'),
             'lds01': SimProcess(tmp, '/dropin_lds01', lidar_model='lds01', world='obstacle',
                                 publish_clock=False),
             'lds02': SimProcess(tmp, '/dropin_lds02', lidar_model='lds02', world='obstacle',
                                 publish_clock=False)}
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('dropin_test_client', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    client = DropinClient(node, executor)
    try:
        assert client.spin_until(lambda: client.cmd_pub.get_subscription_count() > 0, 20.0), \
            'the sim never subscribed cmd_vel as TwistStamped'
        yield client, procs
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        for proc in procs.values():
            proc.stop()


class DropinClient(Spinner):
    """Gazebo-style client of /dropin (and the scans of the lidar-model sims)."""

    def __init__(self, node, executor) -> None:
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String
        self.node, self.executor = node, executor
        self.cmd_pub = node.create_publisher(TwistStamped, '/dropin/cmd_vel', 10)
        self.odoms: List[Odometry] = []
        self.scans = {'default': [], 'lds01': [], 'lds02': []}
        self.joints: List = []
        self.descriptions: List[str] = []
        node.create_subscription(Odometry, '/dropin/odom', self.odoms.append, 10)
        for key, ns in (('default', '/dropin'), ('lds01', '/dropin_lds01'),
                        ('lds02', '/dropin_lds02')):
            node.create_subscription(LaserScan, ns + '/scan', self.scans[key].append, 10)
        node.create_subscription(JointState, '/dropin/joint_states', self.joints.append,
                                 qos_profile_sensor_data)
        self.imus: List = []
        node.create_subscription(Imu, '/dropin/imu', self.imus.append, 10)
        self.latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.string_type = String

    def subscribe_description(self) -> None:
        self.node.create_subscription(self.string_type, '/dropin/robot_description',
                                      lambda m: self.descriptions.append(m.data), self.latched)

    def send(self, v: float, omega: float) -> None:
        msg = TwistStamped()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = 'base_link'
        msg.twist.linear.x = float(v)
        msg.twist.angular.z = float(omega)
        self.cmd_pub.publish(msg)


def test_dropin_defaults_reach_default_qos_clients(dropin) -> None:
    client, _ = dropin
    assert client.spin_until(lambda: len(client.odoms) > 5 and len(client.scans['default']) > 1
                             and len(client.joints) > 5, 20.0), \
        'a reliable (default QoS) client got no odom, scan or joint_states'
    odom = client.odoms[-1]
    assert odom.header.frame_id == 'odom' and odom.child_frame_id == 'base_footprint'
    np.testing.assert_allclose(pose_of(odom), [0.0, 0.0, 0.0], atol=1e-3)   # facing +x
    scan = client.scans['default'][-1]
    assert scan.header.frame_id == 'base_scan'
    assert len(scan.ranges) == len(scan.intensities) == 360
    assert scan.angle_min == 0.0
    assert scan.angle_increment == pytest.approx(2 * math.pi / 360)
    assert (scan.range_min, scan.range_max) == pytest.approx((0.12, 3.5))
    assert np.isinf(np.array(scan.ranges)).all()                # empty world: nothing in range
    joints = client.joints[-1]
    assert list(joints.name) == ['wheel_left_joint', 'wheel_right_joint']
    assert len(joints.position) == len(joints.velocity) == 2
    # About 6 odoms per scan (30 Hz and 5 Hz), counted over the same interval.
    odoms, scans = len(client.odoms), len(client.scans['default'])
    client.spin_for(2.0)
    ratio = (len(client.odoms) - odoms) / max(1, len(client.scans['default']) - scans)
    assert 4.0 <= ratio <= 8.0


def test_dropin_drives_on_twist_stamped_and_holds_the_last_command(dropin) -> None:
    client, _ = dropin
    assert client.spin_until(lambda: bool(client.joints) and bool(client.odoms), 20.0)
    start_x = client.odoms[-1].pose.pose.position.x
    start_wheels = np.array(client.joints[-1].position)
    client.send(0.2, 0.0)                      # one command, then silence
    assert client.spin_until(
        lambda: client.odoms[-1].pose.pose.position.x > start_x + 0.15, 20.0), \
        'a TwistStamped command did not drive the robot'
    moving = client.odoms[-1]
    assert moving.twist.twist.linear.x == pytest.approx(0.2, rel=0.05)
    x1, t1 = moving.pose.pose.position.x, stamp_ns(moving)
    # No command timeout (like turtlebot3_node and OpenCR): still driving a (sim) second
    # later, which is at least a wall second.
    assert client.spin_until(lambda: stamp_ns(client.odoms[-1]) - t1 >= 1_000_000_000, 20.0)
    last = client.odoms[-1]
    held = (stamp_ns(last) - t1) * 1e-9
    assert last.twist.twist.linear.x == pytest.approx(0.2, rel=0.05)
    assert last.pose.pose.position.x - x1 == pytest.approx(0.2 * held, rel=0.1)
    assert abs(last.pose.pose.position.y) < 0.02
    wheels = np.array(client.joints[-1].position)
    assert (wheels - start_wheels > 0.2 / 0.033).all()          # both wheels rolled forward
    np.testing.assert_allclose(client.joints[-1].velocity, 0.2 / 0.033, rtol=0.05)
    client.send(0.0, 0.0)
    assert client.spin_until(lambda: abs(client.odoms[-1].twist.twist.linear.x) < 0.005, 10.0)


def test_dropin_imu_follows_the_drive(dropin) -> None:
    """The imu is in imu_link: orientation = odom yaw, gyro = yaw rate, +g, v*omega lateral."""
    client, _ = dropin
    assert client.spin_until(lambda: len(client.imus) > 3 and bool(client.odoms), 20.0), \
        'a default-QoS client got no imu'
    rest = client.imus[-1]
    assert rest.header.frame_id == 'imu_link'
    assert rest.linear_acceleration.z == pytest.approx(9.80665, abs=0.1)
    client.send(0.2, 1.0)                                   # a steady left turn
    assert client.spin_until(lambda: client.odoms[-1].twist.twist.angular.z > 0.5, 20.0)
    client.spin_for(0.5)                                    # (PyBullet's wheels slip: ~0.8)
    odom = {stamp_ns(m): m for m in client.odoms[-5:]}
    pairs = [(m, odom[stamp_ns(m)]) for m in client.imus[-5:] if stamp_ns(m) in odom]
    assert pairs, 'imu and odom do not share stamps'
    for imu, od in pairs:
        q, p = imu.orientation, od.pose.pose.orientation
        assert (q.z, q.w) == pytest.approx((p.z, p.w), abs=1e-6)
        assert imu.angular_velocity.z == pytest.approx(od.twist.twist.angular.z, abs=0.002)
        assert imu.linear_acceleration.y == pytest.approx(
            od.twist.twist.linear.x * od.twist.twist.angular.z, abs=0.1)
    client.send(0.0, 0.0)
    assert client.spin_until(lambda: abs(client.odoms[-1].twist.twist.angular.z) < 0.01, 10.0)


def test_dropin_latches_the_robot_description(dropin) -> None:
    client, procs = dropin
    assert client.spin_until(lambda: 'sim ready' in procs['default'].log(), 20.0)
    client.subscribe_description()             # late joiner, as RViz or robot_state_publisher
    assert client.spin_until(lambda: bool(client.descriptions), 10.0), \
        'no robot_description for a transient-local subscriber that joined late'
    text = client.descriptions[0]
    for frame in ('base_footprint', 'base_link', 'imu_link', 'base_scan', 'wheel_left_joint',
                  'wheel_right_joint', 'caster_back_link'):
        assert '"%s"' % frame in text
    client.spin_for(0.5)
    assert len(client.descriptions) == 1       # once


def test_dropin_logs_tf_off_once_without_tf2_msgs(dropin) -> None:
    _, procs = dropin
    try:
        import tf2_msgs  # noqa: F401  (present with apt ROS only)
        pytest.skip('tf2_msgs is installed here: /tf is on')
    except ImportError:
        pass
    log = procs['default'].log()
    lines = [line for line in log.splitlines() if 'TF off' in line]
    assert len(lines) == 1 and 'tf2_msgs' in lines[0], log


TWIST_TELEOP = '''
import rclpy, time
from geometry_msgs.msg import Twist
rclpy.init()
node = rclpy.create_node('twist_teleop')
pub = node.create_publisher(Twist, '/dropin/cmd_vel', 10)
end = time.monotonic() + 30
while time.monotonic() < end:
    pub.publish(Twist())
    rclpy.spin_once(node, timeout_sec=0.1)
'''


def test_dropin_names_a_cmd_vel_type_or_qos_mismatch(dropin) -> None:
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    client, procs = dropin
    log = procs['default']
    assert client.spin_until(lambda: 'sim ready' in log.log(), 20.0)
    # A plain-Twist teleop in its own process (one DDS participant cannot hold both types),
    # and a best-effort TwistStamped publisher here.
    teleop = subprocess.Popen([sys.executable, '-c', TWIST_TELEOP], env=dict(os.environ))
    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    sloppy = client.node.create_publisher(TwistStamped, '/dropin/cmd_vel', best_effort)
    try:
        deadline = time.monotonic() + 15.0
        while ('cmd_vel type mismatch' not in log.log() or 'cmd_vel QoS mismatch'
               not in log.log()) and time.monotonic() < deadline:
            client.spin_for(0.1)
        lines = log.log().splitlines()
        types = [line for line in lines if 'cmd_vel type mismatch' in line]
        assert len(types) == 1, log.log()
        assert 'ERROR' in types[0] and '/twist_teleop' in types[0]
        assert 'geometry_msgs/msg/Twist ' in types[0] and 'geometry_msgs/msg/TwistStamped' \
            in types[0] and 'cmd_vel_stamped:=false' in types[0]
        qos = [line for line in lines if 'cmd_vel QoS mismatch' in line]
        assert len(qos) == 1 and 'best_effort' in qos[0] and 'reliable' in qos[0], log.log()
        assert '/dropin_test_client' in qos[0]
        client.spin_for(4.5)                   # two more checks: each mismatch logged once
        again = log.log()
        assert again.count('cmd_vel type mismatch') == 1
        assert again.count('cmd_vel QoS mismatch') == 1
    finally:
        client.node.destroy_publisher(sloppy)
        teleop.terminate()
        teleop.wait(timeout=10)


def test_dropin_lds01_scan_conventions(dropin) -> None:
    client, _ = dropin
    scans = client.scans['lds01']
    assert client.spin_until(lambda: len(scans) >= 3, 20.0)
    for msg in scans[-3:]:
        r = np.array(msg.ranges)
        assert len(r) == len(msg.intensities) == 360 and np.isfinite(r).all()
        assert msg.angle_min == 0.0
        assert msg.angle_max == pytest.approx(2 * math.pi - 2 * math.pi / 360)
        assert (msg.range_min, msg.range_max) == pytest.approx((0.12, 3.5))
        # The obstacle world's cylinder straight ahead; 0.0 (no return) everywhere else.
        assert r[0] == pytest.approx(0.432, abs=0.04)
        assert (r == 0.0).sum() > 300
        assert msg.scan_time == pytest.approx(0.2) and \
            msg.time_increment == pytest.approx(0.2 / 360)


def test_dropin_lds02_scan_conventions(dropin) -> None:
    client, _ = dropin
    scans = client.scans['lds02']
    assert client.spin_until(lambda: len(scans) >= 6, 20.0)
    counts = set()
    for msg in scans[-6:]:
        r = np.array(msg.ranges)
        counts.add(len(r))
        assert 328 <= len(r) <= 347 and len(msg.intensities) == len(r)
        assert 0.0 <= msg.angle_min < math.radians(1.2)
        assert math.radians(358.5) < msg.angle_max < 2 * math.pi
        assert (msg.range_min, msg.range_max) == pytest.approx((0.0, 100.0))
        assert np.isnan(r).sum() > 300 and not (r == 0.0).any() and not np.isinf(r).any()
        angles = msg.angle_min + np.arange(len(r)) * msg.angle_increment
        ahead = ~np.isnan(r) & ((angles < math.radians(8)) | (angles > math.radians(352)))
        assert ahead.any() and np.nanmin(r) == pytest.approx(0.432, abs=0.04)
        assert ahead[np.nanargmin(r)]
    assert len(counts) >= 2                    # the beam count changes from scan to scan


def test_an_empty_start_pose_is_the_worlds_own(tmp_path) -> None:
    # ROS reads `[]` on the command line as an unset parameter: it still means "the world's".
    sim = SimProcess(tmp_path, '/own_start', world='obstacle', publish_clock=False,
                     start_pose='[]')
    try:
        deadline = time.monotonic() + 20
        while 'sim ready' not in sim.log():
            assert sim.proc.poll() is None, sim.log()
            assert time.monotonic() < deadline, 'the sim did not start'
            time.sleep(0.1)
        assert 'start (0, 0, 1.57)' in sim.log()
    finally:
        sim.stop()


def test_the_sim_steps_under_use_sim_time_as_the_only_clock_publisher(tmp_path) -> None:
    # Gazebo-style launches set use_sim_time for every node; the sim is then its own only
    # /clock publisher (a domain of its own here), so its loop must not wait for /clock.
    session = int(os.environ.get('ROS_DOMAIN_ID', '0'))
    domain = next(d for d in range(150, 230) if d != session)
    sim = SimProcess(tmp_path, '/simtime', domain=domain, use_sim_time=True)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('simtime_client', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    client = Spinner()
    client.executor = executor
    odoms: List[Odometry] = []
    clocks: List[Clock] = []
    node.create_subscription(Odometry, '/simtime/odom', odoms.append, 10)
    node.create_subscription(Clock, '/clock', clocks.append, 10)
    cmd_pub = node.create_publisher(TwistStamped, '/simtime/cmd_vel', 10)
    try:
        assert client.spin_until(lambda: len(odoms) > 10 and len(clocks) > 10, 30.0), \
            f'no odom or /clock under use_sim_time ({len(odoms)}, {len(clocks)})\n{sim.log()}'
        assert stamp_ns(odoms[-1]) > stamp_ns(odoms[0])       # sim time advances
        assert client.spin_until(lambda: cmd_pub.get_subscription_count() > 0, 10.0)
        msg = TwistStamped()
        msg.twist.linear.x = 0.2
        cmd_pub.publish(msg)
        assert client.spin_until(lambda: odoms[-1].pose.pose.position.x > 0.05, 10.0), \
            'the robot did not drive under use_sim_time'
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        sim.stop()


def test_gazebo_like_options_give_wheel_odometry_and_gz_beam_spacing(tmp_path) -> None:
    session = int(os.environ.get('ROS_DOMAIN_ID', '0'))
    domain = next(d for d in range(231, 101, -1) if d != session)
    sim = SimProcess(tmp_path, '/gzlike', domain=domain, odom_source='wheels',
                     lidar_model='gazebo', publish_clock=False)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('gzlike_client', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    client = Spinner()
    client.executor = executor
    odoms: List[Odometry] = []
    scans: List[LaserScan] = []
    node.create_subscription(Odometry, '/gzlike/odom', odoms.append, 10)
    node.create_subscription(LaserScan, '/gzlike/scan', scans.append, 10)
    cmd_pub = node.create_publisher(TwistStamped, '/gzlike/cmd_vel', 10)
    try:
        assert client.spin_until(lambda: odoms and scans
                                 and cmd_pub.get_subscription_count() > 0, 30.0), sim.log()
        scan = scans[-1]
        assert len(scan.ranges) == 360 and scan.angle_min == 0.0
        assert scan.angle_increment == pytest.approx(6.28 / 359)
        np.testing.assert_allclose(pose_of(odoms[-1]), [0.0, 0.0, 0.0], atol=1e-6)
        msg = TwistStamped()
        msg.twist.linear.x, msg.twist.angular.z = 0.2, 0.5
        cmd_pub.publish(msg)
        assert client.spin_until(lambda: odoms[-1].pose.pose.position.x > 0.1, 10.0)
        x, y, yaw = pose_of(odoms[-1])
        assert y > 0.0 and yaw > 0.0                    # an arc to the left, from the wheels
        assert odoms[-1].twist.twist.linear.x == pytest.approx(0.2, abs=0.03)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        sim.stop()


def test_cmd_vel_check_waits_for_a_publishers_node_name(monkeypatch) -> None:
    """DDS shows an endpoint before its node's name: the check names the node, once.

    Replays what a loaded machine produced: the first check sees the rmw's placeholder
    name, a later one the real name. One error, with the real name, must come out.
    """
    from types import SimpleNamespace
    from turtlebot_sim import sim_node
    errors: List[str] = []
    info = SimpleNamespace(node_name='_NODE_NAME_UNKNOWN_',
                           node_namespace='_NODE_NAMESPACE_UNKNOWN_',
                           endpoint_gid=[7] * 16, topic_type='geometry_msgs/msg/Twist',
                           qos_profile=SimpleNamespace(reliability=None))
    node = SimpleNamespace(
        cmd_sub=SimpleNamespace(topic_name='/cmd_vel'),
        get_publishers_info_by_topic=lambda topic: [info],
        config=SimpleNamespace(cmd_vel_stamped=True), _cmd_type=sim_node.STAMPED_TYPE,
        _warned_peers=set(), _names=EndpointNames(),
        get_logger=lambda: SimpleNamespace(error=errors.append))
    clock = [100.0]
    monkeypatch.setattr(sim_node.time, 'monotonic', lambda: clock[0])
    sim_node.SimNode.check_cmd_vel_peers(node)
    assert errors == []
    clock[0] += 1.0
    info.node_name, info.node_namespace = 'twist_teleop', '/'
    sim_node.SimNode.check_cmd_vel_peers(node)
    sim_node.SimNode.check_cmd_vel_peers(node)
    assert len(errors) == 1 and '/twist_teleop publishes geometry_msgs/msg/Twist' in errors[0]
    # A publisher that never gets a name is still reported, after the grace period.
    other = SimpleNamespace(node_name='_NODE_NAME_UNKNOWN_', node_namespace='',
                            endpoint_gid=[9] * 16, topic_type='geometry_msgs/msg/Twist',
                            qos_profile=SimpleNamespace(reliability=None))
    node.get_publishers_info_by_topic = lambda topic: [info, other]
    sim_node.SimNode.check_cmd_vel_peers(node)
    assert len(errors) == 1
    clock[0] += NAME_GRACE
    sim_node.SimNode.check_cmd_vel_peers(node)
    assert len(errors) == 2 and 'node is unknown' in errors[1]
