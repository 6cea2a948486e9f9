"""End to end across processes: sim node (lockstep) plus policy node reach the waypoints.

The policy node runs the shipped trained policy (its default checkpoint).
"""
import json
import math
import os
from pathlib import Path
import subprocess
import sys
import time

from demo_recorder.reader import yaw_from_quaternion
from logo_agent.envs.ros import RosLink
from nav_msgs.msg import Odometry
import pytest
from rclpy.qos import DurabilityPolicy, qos_profile_sensor_data, QoSProfile
from std_msgs.msg import Bool, String


pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]
SIM = ROOT / 'install' / 'turtlebot_sim' / 'lib' / 'turtlebot_sim' / 'sim'
POLICY = ROOT / 'install' / 'logo_agent' / 'lib' / 'logo_agent' / 'policy'


def launch(exe, module, namespace, params):
    cmd = [str(exe)] if exe.exists() else [sys.executable, '-m', module]
    cmd += ['--ros-args', '-r', f'__ns:={namespace}']
    for kv in params:
        cmd += ['-p', kv]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ))


class Watcher:
    """Follows the robot's odom and the policy node's latched status under ``namespace``."""

    def __init__(self, namespace):
        self.link = RosLink('watcher', namespace=namespace)
        self.node = self.link.node
        self.pose = None
        self.status = {}
        self.node.create_subscription(Odometry, 'odom', self._on_odom, qos_profile_sensor_data)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(
            String, 'policy/status', lambda m: setattr(self, 'status', json.loads(m.data)),
            latched)

    def _on_odom(self, msg):
        p = msg.pose.pose
        q = p.orientation
        yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
        self.pose = (p.position.x, p.position.y, yaw)

    def close(self):
        self.link.close()


@pytest.mark.parametrize('task, trigger, rate, waypoints, stamped', [
    # Two waypoints, as fast as lockstep goes.
    ('waypoint', 'odom', 10.0, (0.3, 1.0, 0.3, 2.0), False),
    # The control timer drives the sim; TwistStamped cmd_vel.
    ('waypoint', 'timer', 50.0, (0.5, 1.0), True),
    # Obstacle world, lidar on: the censored behavior policy on the 9-dim observation.
    ('obstacle', 'odom', 10.0, (0.8, 1.0), False),
])
def test_sim_and_policy_node_reach_the_waypoints(task, trigger, rate, waypoints, stamped):
    ns = f'/e2e_{task}_{trigger}'
    flag = str(stamped).lower()
    world, lidar = ('obstacle', 'true') if task == 'obstacle' else ('empty', 'false')
    sim = launch(SIM, 'turtlebot_sim.sim_node', ns,
                 ['mode:=lockstep', f'world:={world}', f'lidar:={lidar}',
                  'publish_clock:=false', f'cmd_vel_stamped:={flag}'])
    wp = '[' + ', '.join(str(v) for v in waypoints) + ']'
    policy = launch(POLICY, 'logo_agent.nodes.policy_node', ns,
                    [f'task:={task}', f'trigger:={trigger}', f'control_rate:={rate}',
                     f'waypoints:={wp}', 'sensor_timeout:=1.0', f'cmd_vel_stamped:={flag}'])
    watcher = Watcher(ns)
    try:
        deadline = time.monotonic() + 90
        while watcher.status.get('reason') != 'goal reached' and time.monotonic() < deadline:
            assert policy.poll() is None, policy.stderr.read()
            time.sleep(0.05)
        assert watcher.status.get('reason') == 'goal reached', watcher.status
        assert watcher.status['goal_index'] == len(waypoints) // 2
        assert f'{task}_' in watcher.status['policy']  # the shipped policy by default
        # The lockstep sim republishes its last state every second while idle.
        watcher.pose = None
        deadline = time.monotonic() + 5
        while watcher.pose is None and time.monotonic() < deadline:
            time.sleep(0.05)
        x, y, _ = watcher.pose
        # Within the task's tolerance (5 cm per axis, in the tracking frame, so up to the
        # diagonal) of the goal, plus the one period (2.2 cm) a command already in flight
        # can still move the robot in timer mode.
        assert math.hypot(x - waypoints[-2], y - waypoints[-1]) <= 0.05 * math.sqrt(2) + 0.03
    finally:
        watcher.close()
        for proc in (policy, sim):
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()


@pytest.mark.parametrize('lidar_model, world, goal', [
    ('lds01', 'paper_obstacle', (0.0, 1.0)), ('lds02', 'obstacle', (1.0, 0.0))])
def test_obstacle_policy_goes_around_the_cylinder_with_real_lidar_conventions(
        lidar_model, world, goal):
    """The shipped obstacle policy, through the policy node, on scans shaped like a real driver's.

    The sim node starts where a real robot's odom does, (0, 0) facing +x. In the task's world
    the 0.2 m cylinder stands 0.5 m to the left and the goal 1 m to the left, behind it, as in
    training; in the ``obstacle`` world a 0.1 m cylinder stands 0.5 m straight ahead and the
    goal 1 m ahead, a direction the policy never trained on (the node turns its frame). ``lds01``
    publishes 0.0 for no return, ``lds02`` a beam count that changes from scan to scan and NaN
    for empty bins: read by index or with 0.0 as a range, the policy sees walls everywhere and
    never arrives.
    """
    ns = f'/e2e_lidar_{lidar_model}'
    sim = launch(SIM, 'turtlebot_sim.sim_node', ns,
                 ['mode:=lockstep', f'world:={world}', 'lidar:=true', 'publish_clock:=false',
                  f'lidar_model:={lidar_model}'])
    watcher = Watcher(ns)
    collisions = []
    watcher.node.create_subscription(Bool, 'collision',
                                     lambda m: collisions.append(bool(m.data)), 10)
    procs = [sim]
    try:
        # Hear the idle sim (it republishes its state every second) before the robot moves:
        # on a loaded machine discovery can take longer than the drive, and every step counts.
        deadline = time.monotonic() + 30
        while not collisions and time.monotonic() < deadline:
            assert sim.poll() is None, sim.stderr.read()
            time.sleep(0.05)
        assert collisions, 'no collision message from the sim node in 30 s'
        policy = launch(POLICY, 'logo_agent.nodes.policy_node', ns,
                        ['task:=obstacle', 'trigger:=odom', f'waypoints:=[{goal[0]}, {goal[1]}]',
                         'sensor_timeout:=1.0'])
        procs.insert(0, policy)
        deadline = time.monotonic() + 90
        while watcher.status.get('reason') != 'goal reached' and time.monotonic() < deadline:
            assert policy.poll() is None, policy.stderr.read()
            assert sim.poll() is None, sim.stderr.read()
            time.sleep(0.05)
        assert watcher.status.get('reason') == 'goal reached', watcher.status
        assert collisions and not any(collisions), 'the robot touched the cylinder'
        x, y, _ = watcher.pose
        assert math.hypot(x - goal[0], y - goal[1]) <= 0.05 * math.sqrt(2) + 0.03
    finally:
        watcher.close()
        for proc in procs:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
