"""The policy node across processes: it drives, and it stops when in doubt.

A test-side rclpy node plays the robot (publishes odom, listens to cmd_vel); the policy node
runs as its installed executable in its own process.
"""
import json
import math
import os
from pathlib import Path
import subprocess
import sys
import threading
import time

from demo_recorder.recipe import stop_processes
from logo_agent.core.inference import NumpyPolicy
from logo_agent.tasks import load_task_config
import numpy as np
import pytest

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[3]
EXE = ROOT / 'install' / 'logo_agent' / 'lib' / 'logo_agent' / 'policy'
FORWARD, LEFT = 12, 14   # (0.22, 0) and (0.22, 1.5) in config/tasks/waypoint.yaml


def fixed_policy(path, action, task='waypoint'):
    """Write a tiny policy that always picks ``action`` (its last bias dominates)."""
    cfg = load_task_config(task)
    dim = cfg.observation_dim
    rng = np.random.default_rng(0)
    bias = np.zeros(15)
    bias[action] = 5.0
    layers = [(0.01 * rng.normal(size=(8, dim)), np.zeros(8)),
              (0.01 * rng.normal(size=(15, 8)), bias)]
    meta = {'env_id': 'test', 'task': cfg.name, 'observation': {'dim': dim},
            'action': {'type': 'discrete', 'n': 15, 'table': cfg.action_table.tolist()},
            'network': {'hidden': [8], 'activation': 'tanh'}, 'task_frame': cfg.frame}
    NumpyPolicy(layers, 'tanh', np.zeros(dim), np.ones(dim), meta).save_npz(path)
    return str(path)


def command(*extra):
    exe = [str(EXE)] if EXE.exists() else [sys.executable, '-m', 'logo_agent.nodes.policy_node']
    return exe + ['--ros-args'] + [a for kv in extra for a in ('-p', kv)]


class FakeRobot:
    """Publishes odom on demand, records every cmd_vel with its arrival time."""

    def __init__(self, namespace='/pt'):
        import rclpy
        from geometry_msgs.msg import TwistStamped
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
        from std_msgs.msg import String
        self.rclpy = rclpy
        self.ctx = rclpy.Context()
        rclpy.init(args=[], context=self.ctx)
        self.node = rclpy.create_node('fake_robot', namespace=namespace, context=self.ctx)
        self.Odometry = Odometry
        self.odom_pub = self.node.create_publisher(Odometry, 'odom', qos_profile_sensor_data)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.ckpt_pub = self.node.create_publisher(String, 'new_checkpoint', latched)
        self.String = String
        self.cmds = []
        self.status = []
        self.lock = threading.Lock()
        self.node.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd, 10)
        from geometry_msgs.msg import PoseStamped
        self.PoseStamped = PoseStamped
        self.goal_pub = self.node.create_publisher(PoseStamped, 'goal_pose', 10)
        self.node.create_subscription(String, 'policy/status', self._on_status, latched)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.running = True
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while self.running and self.ctx.ok():
            self.executor.spin_once(timeout_sec=0.02)

    def _on_cmd(self, msg):
        with self.lock:  # rounded: the action table may have passed through float32
            self.cmds.append((time.monotonic(), round(msg.twist.linear.x, 5),
                              round(msg.twist.angular.z, 5)))

    def _on_status(self, msg):
        with self.lock:
            self.status.append(json.loads(msg.data))

    def publish_odom(self, x=0.0, y=0.0, yaw=math.pi / 2):
        msg = self.Odometry()
        msg.header.frame_id = 'odom'
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
        msg.pose.pose.orientation.z = math.sin(yaw / 2)
        msg.pose.pose.orientation.w = math.cos(yaw / 2)
        self.odom_pub.publish(msg)

    def publish_goal(self, x, y, frame='odom'):
        msg = self.PoseStamped()
        msg.header.frame_id = frame
        msg.pose.position.x, msg.pose.position.y = float(x), float(y)
        msg.pose.orientation.w = 1.0
        self.goal_pub.publish(msg)

    def drive_odom(self, seconds, rate=20.0, **pose):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.publish_odom(**pose)
            time.sleep(1.0 / rate)

    def commands_since(self, t0):
        with self.lock:
            return [c for c in self.cmds if c[0] >= t0]

    def close(self):
        self.running = False
        self.thread.join(timeout=2)
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def robot():
    fake = FakeRobot()
    yield fake
    fake.close()


def start_policy(*params):
    proc = subprocess.Popen(command('use_sim_time:=false', *params) + ['-r', '__ns:=/pt'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ))
    return proc


def wait_for(predicate, timeout, what):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.02)
    raise AssertionError(f'timed out waiting for {what}')


def last_command_after(robot, t0, what):
    """Return the newest command received after ``t0``, waiting for one (load can delay it)."""
    wait_for(lambda: robot.commands_since(t0), 10, what)
    return robot.commands_since(t0)[-1]


def stop(proc):
    return stop_processes([proc])[0]


def test_help_exits_zero():
    for name in ('policy', 'learner'):
        exe = ROOT / 'install' / 'logo_agent' / 'lib' / 'logo_agent' / name
        out = subprocess.run([str(exe), '--help'], capture_output=True, text=True, timeout=60)
        assert out.returncode == 0 and 'usage' in out.stdout


def test_drives_then_stops_within_timeout_when_odom_stops(robot, tmp_path):
    timeout = 0.5
    proc = start_policy(f'checkpoint:={fixed_policy(tmp_path / "f.npz", FORWARD)}',
                        'waypoints:=[0.0, 1.0]', f'sensor_timeout:={timeout}',
                        'control_rate:=20.0')
    try:
        # Odom flows: the robot is told to go straight at full speed.
        t_start = time.monotonic()
        wait_for(lambda: any(c[1] > 0.2 for c in robot.commands_since(t_start)) or (
            robot.publish_odom() or False), 30, 'a driving command')
        t_drive = time.monotonic()
        robot.drive_odom(1.0)
        last_command_after(robot, t_drive, 'commands while odom flows')
        driving = robot.commands_since(t_drive)
        assert all(c[1:] == (0.22, 0.0) for c in driving)
        # Odom stops: within the timeout (plus a control period and DDS slack) -> zero.
        t_stop = time.monotonic()
        time.sleep(timeout + 1.0)
        after = robot.commands_since(t_stop)
        first_zero = next(c[0] for c in after if c[1:] == (0.0, 0.0))
        assert first_zero - t_stop <= timeout + 0.5
        assert all(c[1:] == (0.0, 0.0) for c in after if c[0] >= first_zero)
        # Invalid odom (NaN) stops at once, valid odom drives again.
        t_valid = time.monotonic()
        robot.drive_odom(0.5)
        assert last_command_after(robot, t_valid, 'a command on valid odom')[1] == 0.22
        t_nan = time.monotonic()
        robot.drive_odom(0.5, x=float('nan'))
        after_nan = robot.commands_since(t_nan)
        first_zero = next(i for i, c in enumerate(after_nan) if c[1:] == (0.0, 0.0))
        assert all(c[1:] == (0.0, 0.0) for c in after_nan[first_zero:])
        with robot.lock:
            reasons = {s['reason'] for s in robot.status}
        assert {'tracking', 'odom stale', 'odom invalid'} <= reasons
        # Ctrl-C: a final zero command and a clean exit.
        robot.drive_odom(0.3)
        t_int = time.monotonic()
        assert stop(proc) == 0
        time.sleep(0.3)
        assert robot.commands_since(t_int)[-1][1:] == (0.0, 0.0)
    finally:
        stop(proc)


def test_stops_at_the_last_waypoint_and_hot_reloads(robot, tmp_path):
    proc = start_policy(f'checkpoint:={fixed_policy(tmp_path / "f.npz", FORWARD)}',
                        'waypoints:=[0.0, 1.0]', 'control_rate:=20.0',
                        'checkpoint_topic:=new_checkpoint')
    try:
        wait_for(lambda: robot.publish_odom() or any(
            c[1] > 0 for c in robot.commands_since(0)), 30, 'a driving command')
        # New checkpoint published by "the learner": the node switches to it.
        robot.ckpt_pub.publish(robot.String(data=fixed_policy(tmp_path / 'l.npz', LEFT)))
        wait_for(lambda: robot.publish_odom() or any(
            c[2] == 1.5 for c in robot.commands_since(time.monotonic() - 0.1)), 10,
            'the reloaded policy to turn')
        # A policy for another task is refused; the current one keeps driving.
        robot.ckpt_pub.publish(robot.String(
            data=fixed_policy(tmp_path / 'o.npz', FORWARD, task='obstacle')))
        wait_for(lambda: robot.status and 'does not match' in robot.status[-1]['error'], 10,
                 'the refusal in the status')
        t_keep = time.monotonic()
        robot.drive_odom(0.3)
        assert last_command_after(robot, t_keep, 'a command after the refusal')[2] == 1.5
        # At the waypoint (within 5 cm): stop, status says so.
        t_goal = time.monotonic()
        robot.drive_odom(0.5, x=0.02, y=0.97)
        assert last_command_after(robot, t_goal, 'a command at the goal')[1:] == (0.0, 0.0)
        assert robot.status[-1]['reason'] == 'goal reached'
        # The ~/reload service re-reads the checkpoint parameter (the forward policy).
        from std_srvs.srv import Trigger
        client = robot.node.create_client(Trigger, 'policy/reload')
        assert client.wait_for_service(timeout_sec=10)
        future = client.call_async(Trigger.Request())
        wait_for(future.done, 10, 'the reload service')
        assert future.result().success and future.result().message.endswith('f.npz')
        # A goal_pose (RViz's goal tool) replaces the list: it drives again.
        robot.publish_goal(0.0, 2.0)
        t_new_goal = time.monotonic()
        robot.drive_odom(0.5, x=0.02, y=0.97)
        assert last_command_after(robot, t_new_goal, 'a command for the new goal')[1:] == (
            0.22, 0.0)
        assert robot.status[-1]['goal'] == [0.0, 2.0] and robot.status[-1]['num_goals'] == 1
        assert robot.status[-1]['reloads'] == 2
    finally:
        stop(proc)


def test_refuses_a_policy_for_another_task(tmp_path):
    ckpt = fixed_policy(tmp_path / 'o.npz', FORWARD, task='obstacle')
    out = subprocess.run(command(f'checkpoint:={ckpt}', 'task:=waypoint'), capture_output=True,
                         text=True, timeout=60)
    assert out.returncode != 0
    assert 'observation dim 9 does not match the task observation dim 3' in out.stderr
    assert 'Traceback' not in out.stderr


def test_control_timer_follows_sim_time(robot, tmp_path):
    from rosgraph_msgs.msg import Clock
    clock_pub = robot.node.create_publisher(Clock, '/clock', 10)
    sim_ns = [0]

    def advance(seconds, step=0.01):
        for _ in range(int(round(seconds / step))):
            sim_ns[0] += int(step * 1e9)
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(sim_ns[0], 1_000_000_000)
            clock_pub.publish(msg)
            if (sim_ns[0] // 10_000_000) % 5 == 0:
                robot.publish_odom()
            time.sleep(0.001)

    proc = subprocess.Popen(
        command(f'checkpoint:={fixed_policy(tmp_path / "f.npz", FORWARD)}',
                'waypoints:=[0.0, 1.0]', 'control_rate:=10.0', 'sensor_timeout:=0.5')
        + ['-r', '__ns:=/pt', '-p', 'use_sim_time:=true'],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    try:
        end = time.monotonic() + 30
        while not any(c[1] == 0.22 for c in robot.commands_since(0)):
            assert time.monotonic() < end, 'no driving command under sim time'
            advance(0.2)
        # 2 s of sim time -> about 20 ticks at 10 Hz, however long it takes on the wall.
        t0 = time.monotonic()
        advance(2.0)
        time.sleep(0.2)
        ticks = len(robot.commands_since(t0))
        assert 15 <= ticks <= 25, ticks
        # Sim time frozen for a wall second, odom still flowing: the timer does not fire.
        t1 = time.monotonic()
        robot.drive_odom(1.0)
        assert len(robot.commands_since(t1 + 0.1)) == 0
        # Frozen clock and no odom either: the wall-clock watchdog stops the robot anyway.
        t2 = time.monotonic()
        time.sleep(1.0)
        late = robot.commands_since(t2)
        assert late and all(c[1:] == (0.0, 0.0) for c in late)
    finally:
        stop(proc)


def test_goals_outside_the_odom_frame_are_refused(robot, tmp_path):
    proc = start_policy(f'checkpoint:={fixed_policy(tmp_path / "f.npz", FORWARD)}',
                        'control_rate:=20.0')
    try:
        wait_for(lambda: robot.publish_odom() or (
            robot.status and robot.status[-1]['reason'] == 'no goal'), 30, 'no goal')
        robot.publish_goal(0.0, 1.0, frame='map')  # RViz with Fixed Frame map
        wait_for(lambda: robot.publish_odom() or 'refused' in robot.status[-1]['error'], 10,
                 'the refusal')
        error = robot.status[-1]['error']
        assert "'map'" in error and "'odom'" in error and 'odom_frame' in error, error
        t_refused = time.monotonic()
        robot.drive_odom(0.5)
        assert robot.status[-1]['num_goals'] == 0
        assert not any(c[1] > 0 for c in robot.commands_since(t_refused))
        # An empty frame_id (a hand-written goal) is taken as odom; a leading '/' is ignored.
        for frame, goal in (('', (0.0, 1.0)), ('/odom', (0.0, 2.0))):
            t_goal = time.monotonic()
            robot.publish_goal(*goal, frame=frame)
            robot.drive_odom(0.5)
            assert robot.status[-1]['goal'] == list(goal) and not robot.status[-1]['error']
            assert last_command_after(robot, t_goal, f'driving to a goal in {frame!r}')[1] > 0
    finally:
        stop(proc)
