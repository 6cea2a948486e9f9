"""The policy node on a stand-in Jazzy TurtleBot3 bringup (test/helpers/fake_tb3.py).

The stand-in follows ROBOTIS's conventions, not ours: TwistStamped-only ``cmd_vel``
(reliable, depth 10), firmware clamping, a command held forever, reliable odom from (0, 0, 0)
facing +x, best-effort LDS-01 or LDS-02 scans. The policy node gets nothing but ``task`` and
odom-frame ``waypoints``; each case runs in its own ROS domain (loopback only).

The stop tests run the documented start commands against the stand-in bringup and a
stand-in twist_mux (test/helpers/twist_mux_standin.py, rebuilt from ros-teleop/twist_mux:
forwarding only inside input callbacks) with the zero publisher of cmd_vel_mux.launch.py
(test/helpers/topic_pub_standin.py, as ``ros2 topic pub``). They signal every process of a
command at once, as a Ctrl-C in the terminal of ``ros2 launch`` does, and check what the
base, which holds its last command forever, ends up holding. The policy is started with the
exact command line docs/DEPLOY.md gives.
"""
import importlib.util
import json
import math
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import threading
import time

import pytest

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]
# Shared by the tests that read the docs' commands (pytest imports in importlib mode).
_spec = importlib.util.spec_from_file_location('doc_commands', ROOT / 'test' / 'helpers' /
                                               'doc_commands.py')
_doc_module = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_doc_module)
doc_commands = _doc_module.doc_commands
FAKE = Path(__file__).resolve().parent / 'helpers' / 'fake_tb3.py'
POLICY = ROOT / 'install' / 'logo_agent' / 'lib' / 'logo_agent' / 'policy'
SENSOR_TIMEOUT = 0.5  # the policy node's default


class Process:
    """A child process in its own ROS domain; stdout parsed as JSON lines, stderr to a file.

    ``group``: the process group to join (0: lead a new one), as the children of one
    ``ros2 launch`` share its terminal's foreground group.
    """

    def __init__(self, cmd, domain, log_path, group=None):
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        self.log_path = log_path
        self.log = open(log_path, 'w')
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self.log, text=True,
                                     env=env, process_group=group)
        self.lines = []
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        for line in self.proc.stdout:
            try:
                self.lines.append(json.loads(line))
            except ValueError:
                continue

    @property
    def last(self):
        return self.lines[-1] if self.lines else None

    def stderr(self):
        self.log.flush()
        return Path(self.log_path).read_text()

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()


class Status:
    """Follows the policy node's latched ~/status in the given domain."""

    def __init__(self, domain):
        from logo_agent.envs.ros import RosLink
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from std_msgs.msg import String
        self.link = RosLink('standin_watcher', domain_id=domain)
        self.node = self.link.node
        self.status = {}
        self.reasons = []  # every reason in turn
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(String, 'policy/status', self._on_status, latched)

    def _on_status(self, msg):
        self.status = json.loads(msg.data)
        if not self.reasons or self.reasons[-1] != self.status['reason']:
            self.reasons.append(self.status['reason'])

    def close(self):
        self.link.close()


def domain():
    """Return a fresh ROS domain for one case, away from the session's."""
    session = int(os.environ.get('ROS_DOMAIN_ID', '0'))
    return random.choice([d for d in range(101, 200) if d != session])


def start_fake(dom, tmp_path, *args):
    return Process([sys.executable, str(FAKE), *args], dom, tmp_path / 'fake_tb3.log')


def policy_exe():
    return [str(POLICY)] if POLICY.exists() else [sys.executable, '-m',
                                                  'logo_agent.nodes.policy_node']


def start_policy(dom, tmp_path, *params):
    cmd = policy_exe() + ['--ros-args'] + [a for kv in params for a in ('-p', kv)]
    return Process(cmd, dom, tmp_path / 'policy.log')


def wait_for(predicate, timeout, what, procs=()):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for proc in procs:
            assert proc.proc.poll() is None, f'{what}: a process died\n{proc.stderr()[-2000:]}'
        if predicate():
            return
        time.sleep(0.02)
    raise AssertionError(f'timed out waiting for {what}')


def run_to_goal(tmp_path, lidar, task, waypoints, cylinder=None, timeout=30.0):
    dom = domain()
    fake = start_fake(dom, tmp_path, '--lidar', lidar,
                      *(['--cylinder', *map(str, cylinder)] if cylinder else []))
    flat = '[' + ', '.join(str(v) for v in waypoints) + ']'
    policy = start_policy(dom, tmp_path, f'task:={task}', f'waypoints:={flat}')
    status = Status(dom)
    try:
        wait_for(lambda: status.status.get('reason') == 'goal reached', timeout,
                 f'goal reached (status {status.status}, robot {fake.last})', (fake, policy))
        assert status.status['goal_index'] == len(waypoints) // 2
        time.sleep(0.5)  # the robot holds the last command it got: it must be the stop
        final = fake.last
        assert final['cmd'] == [0.0, 0.0], final
        history = list(fake.lines)
        # A compatible robot: not one error (a false graph alarm would cry wolf).
        assert '[ERROR]' not in policy.stderr(), policy.stderr()
    finally:
        status.close()
        policy.stop()
        fake.stop()
    return final, history, policy


@pytest.mark.parametrize('lidar', ['lds01', 'lds02'])
def test_policy_node_reaches_odom_frame_waypoints_from_the_robots_start(tmp_path, lidar):
    # Odom starts at (0, 0) facing +x: 0.6 m ahead, then 0.3 m further and 0.4 m left.
    waypoints = (0.6, 0.0, 0.9, 0.4)
    final, history, _ = run_to_goal(tmp_path, lidar, 'waypoint', waypoints)
    x, y, _ = final['pose']
    # The task's tolerance (5 cm per axis in the tracking frame, up to the diagonal) plus
    # the firmware's 0.01 m/s truncation acting during the last command period.
    assert math.hypot(x - waypoints[-2], y - waypoints[-1]) <= 0.05 * math.sqrt(2) + 0.02
    assert max(s['cmd'][0] for s in history) <= 0.2109  # clamped like OpenCR (0.2108)


@pytest.mark.parametrize('lidar', ['lds01', 'lds02'])
def test_obstacle_policy_goes_around_a_cylinder_between_start_and_goal(tmp_path, lidar):
    cylinder = (0.5, 0.0, 0.1)
    final, history, _ = run_to_goal(tmp_path, lidar, 'obstacle', (1.0, 0.0), cylinder)
    assert not any(s['collided'] for s in history), min(s['clearance'] for s in history)
    assert min(s['clearance'] for s in history) > 0.0
    x, y, _ = final['pose']
    assert math.hypot(x - 1.0, y) <= 0.05 * math.sqrt(2) + 0.02


def test_stale_odom_stops_a_robot_that_holds_its_command(tmp_path):
    dom = domain()
    fake = start_fake(dom, tmp_path, '--lidar', 'lds01')
    policy = start_policy(dom, tmp_path, 'task:=waypoint', 'waypoints:=[5.0, 0.0]')
    try:
        wait_for(lambda: fake.last and fake.last['cmd'][0] > 0.1, 20, 'driving',
                 (fake, policy))
        t_freeze = time.monotonic()
        fake.proc.send_signal(signal.SIGUSR1)  # odom stops; the robot keeps driving
        wait_for(lambda: fake.last['cmd'] == [0.0, 0.0] and fake.last['t'] > t_freeze, 5,
                 'the zero command', (fake, policy))
        stopped = next(s for s in fake.lines if s['t'] > t_freeze and s['cmd'] == [0.0, 0.0])
        # sensor_timeout, plus the control/watchdog period, the 50 ms report and DDS slack.
        assert stopped['t'] - t_freeze <= SENSOR_TIMEOUT + 0.4
        count = stopped['cmds']
        time.sleep(1.0)
        assert fake.last['cmds'] == count  # one zero, then nothing (no stream)
    finally:
        policy.stop()
        fake.stop()


def test_an_odometry_reset_stops_the_robot_until_odom_is_continuous_again(tmp_path):
    """turtlebot3_node's /reset: 1 s (5 upstream) with nothing read or sent, then odom at 0.

    The policy stops on the stale odom (the base reads that zero when its executor wakes),
    holds on the gap and the jump, and drives again only after continuous fresh odom.
    """
    from std_srvs.srv import Trigger
    dom = domain()
    fake = start_fake(dom, tmp_path, '--lidar', 'lds01', '--reset-sleep', '1.0')
    policy = start_policy(dom, tmp_path, 'task:=waypoint', 'waypoints:=[3.0, 0.0]')
    status = Status(dom)
    try:
        wait_for(lambda: fake.last and fake.last['cmd'][0] > 0.1, 30, 'driving',
                 (fake, policy))
        client = status.node.create_client(Trigger, 'reset')
        assert client.wait_for_service(timeout_sec=10)
        t_call = time.monotonic()
        seen = len(status.reasons)
        future = client.call_async(Trigger.Request())
        wait_for(future.done, 10, 'the reset', (fake, policy))
        wait_for(lambda: fake.last['t'] > t_call + 1.5 and fake.last['cmd'][0] > 0.1, 10,
                 'driving again', (fake, policy))
        after = [s for s in fake.lines if s['t'] > t_call]
        assert any(s['cmd'] == [0.0, 0.0] for s in after), 'the robot never stopped'
        assert abs(fake.last['pose'][0] - after[0]['pose'][0]) < 3.0
        reasons = status.reasons[seen:]  # since the reset: stale, held, then tracking again
        held = [r for r in reasons if r in ('odom gap', 'odom jump')]
        # (the stand-in's one executor also stalls its lidar: either may go stale first)
        assert reasons and reasons[0] in ('odom stale', 'scan stale') and held, status.reasons
        assert reasons.index(held[0]) < reasons.index('tracking'), status.reasons
        jump = [line for line in policy.stderr().splitlines() if 'an odometry reset?' in line]
        assert jump, policy.stderr()[-2000:]
    finally:
        status.close()
        policy.stop()
        fake.stop()


def test_incompatible_endpoints_are_each_logged_once_naming_both_sides(tmp_path):
    """Log a Twist-only bringup, an unmatched scan QoS and a later wrong-type odom once each.

    The bringup runs with enable_stamped_cmd_vel false; the scan QoS cannot match because
    the node is told to ask for reliable; the odom publisher appears after start-up.
    """
    dom = domain()
    fake = start_fake(dom, tmp_path, '--lidar', 'lds01', '--twist')
    policy = start_policy(dom, tmp_path, 'task:=waypoint', 'waypoints:=[0.5, 0.0]',
                          'qos_overrides./scan.subscription.reliability:=reliable')
    status = Status(dom)
    try:
        def errors():
            return [line for line in policy.stderr().splitlines() if '[ERROR]' in line]

        wait_for(lambda: len(errors()) >= 2, 15, 'the mismatch errors', (fake, policy))
        cmd_line = next(e for e in errors() if '/cmd_vel' in e)
        for needle in ('geometry_msgs/msg/TwistStamped', '/turtlebot3_node',
                       'subscribes geometry_msgs/msg/Twist:', 'cmd_vel_stamped: false'):
            assert needle in cmd_line, cmd_line
        scan_line = next(e for e in errors() if '/scan' in e)
        for needle in ('/hlds_laser_publisher', 'best_effort', 'reliable',
                       'qos_overrides./scan.subscription'):
            assert needle in scan_line, scan_line
        # A publisher of another type on odom appears later: logged once, by name.
        from geometry_msgs.msg import PoseStamped
        intruder = status.node.create_publisher(PoseStamped, 'odom', 10)
        wait_for(lambda: any('/odom' in e for e in errors()), 10, 'the odom error',
                 (fake, policy))
        time.sleep(2.5)  # two more graph checks: nothing is logged twice
        lines = errors()
        assert len(lines) == 3, lines
        odom_line = next(e for e in lines if '/odom' in e)
        assert '/standin_watcher' in odom_line and 'geometry_msgs/msg/PoseStamped' in odom_line
        assert len(status.status.get('graph_errors', [])) == 3
        assert fake.last['cmds'] == 0  # nothing reached the Twist-only robot
        status.node.destroy_publisher(intruder)
    finally:
        status.close()
        policy.stop()
        fake.stop()


# -- stopping, however it happens ------------------------------------------------------------

MUX = Path(__file__).resolve().parent / 'helpers' / 'twist_mux_standin.py'
TOPIC_PUB = Path(__file__).resolve().parent / 'helpers' / 'topic_pub_standin.py'
DEPLOY = ROOT / 'docs' / 'DEPLOY.md'
STOP_WITHIN = 1.0  # s: the last command the base receives is zero this soon after the event


def deploy_commands():
    """Return the ``ros2 run logo_agent policy`` command lines of DEPLOY.md, as words."""
    return [words[4:] for words in doc_commands(DEPLOY)
            if words[:4] == ['ros2', 'run', 'logo_agent', 'policy'] and '--ros-args' in words]


def deploy_policy_args(through_mux):
    """Return the arguments DEPLOY.md gives the policy node, with or without twist_mux."""
    found = [w for w in deploy_commands() if ('cmd_vel_policy' in ' '.join(w)) == through_mux]
    assert found, f'DEPLOY.md gives no policy command {"for" if through_mux else "without"} ' \
                  'the twist_mux setup'
    args = found[0]
    # The params file path is the robot's install; here it is the repository's config.
    return [str(ROOT / 'config' / 'policy.yaml') if a.endswith('config/policy.yaml') else a
            for a in args]


def start_setup(dom, tmp_path, through_mux):
    """Start a documented setup in one process group: [policy] or [policy, mux, idle]."""
    procs = {'policy': Process(policy_exe() + deploy_policy_args(through_mux), dom,
                               tmp_path / 'policy.log', group=0)}
    group = procs['policy'].proc.pid
    if through_mux:
        # cmd_vel_mux.launch.py: twist_mux with config/twist_mux.yaml, its output remapped to
        # the robot's cmd_vel, and zeros on cmd_vel_idle at 10 Hz.
        procs['mux'] = Process(
            [sys.executable, str(MUX), '--ros-args', '--params-file',
             str(ROOT / 'config' / 'twist_mux.yaml'), '-r', 'cmd_vel_out:=cmd_vel'],
            dom, tmp_path / 'mux.log', group=group)
        procs['idle'] = Process(
            [sys.executable, str(TOPIC_PUB), '--rate', '10', '--node-name', 'cmd_vel_idle',
             'cmd_vel_idle'], dom, tmp_path / 'idle.log', group=group)
    return procs


def assert_base_holds_zero(fake, t_event, procs):
    """Wait for the signalled processes to exit, then check what the base holds since when."""
    end = time.monotonic() + 10
    while time.monotonic() < end and any(p.proc.poll() is None for p in procs):
        time.sleep(0.05)
    settle = max(time.monotonic(), t_event + STOP_WITHIN) + 0.6
    wait_for(lambda: fake.last['t'] > settle, 5, 'the base reports', (fake,))
    late = [s for s in fake.lines if s['t'] >= t_event + STOP_WITHIN]
    moving = [s for s in late if s['cmd'] != [0.0, 0.0]]
    assert late and not moving, (f'the base still holds {moving[-1]["cmd"]} '
                                 f'{moving[-1]["t"] - t_event:.2f} s after the event')


def run_stop_case(tmp_path, through_mux, event):
    dom = domain()
    fake = start_fake(dom, tmp_path, '--lidar', 'lds01')
    procs = start_setup(dom, tmp_path, through_mux)
    try:
        wait_for(lambda: fake.last and fake.last['cmd'][0] > 0.1, 30, 'driving',
                 [fake, *procs.values()])
        t_event = time.monotonic()
        signalled = event(procs)
        assert_base_holds_zero(fake, t_event, signalled)
        alive = {name for name, proc in procs.items() if proc.proc.poll() is None}
        return {name: proc.stderr() for name, proc in procs.items()}, alive
    finally:
        for proc in procs.values():
            proc.stop()
        fake.stop()


def signal_all(sig):
    """Signal every process of the command at once (its process group)."""
    def event(procs):
        os.killpg(procs['policy'].proc.pid, sig)
        return list(procs.values())
    return event


@pytest.mark.parametrize('through_mux', [False, True], ids=['direct', 'twist_mux'])
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM, signal.SIGHUP],
                         ids=['SIGINT', 'SIGTERM', 'SIGHUP'])
def test_a_signal_to_every_process_leaves_the_base_holding_zero(tmp_path, through_mux, sig):
    logs, _ = run_stop_case(tmp_path, through_mux, signal_all(sig))
    assert '[ERROR]' not in logs['policy'], logs['policy']


def test_a_killed_policy_behind_the_mux_leaves_the_base_holding_zero(tmp_path):
    def kill_policy(procs):
        procs['policy'].proc.kill()
        return [procs['policy']]
    run_stop_case(tmp_path, True, kill_policy)


def test_a_mux_that_exits_first_leaves_the_base_holding_zero(tmp_path):
    # Ctrl-C on cmd_vel_mux.launch.py on the robot while the policy runs on the PC.
    def stop_mux(procs):
        for name in ('mux', 'idle'):
            procs[name].proc.send_signal(signal.SIGINT)
        return [procs['mux'], procs['idle']]
    _, alive = run_stop_case(tmp_path, True, stop_mux)
    assert 'policy' in alive, 'the policy must stay up (and stopped)'


def test_a_mux_that_dies_without_a_word_leaves_the_base_holding_zero(tmp_path):
    # SIGKILL: DDS takes its lease time to notice; the silence on cmd_vel tells at once.
    def kill_mux(procs):
        procs['mux'].proc.kill()
        return [procs['mux']]
    run_stop_case(tmp_path, True, kill_mux)


def test_a_base_of_another_type_behind_the_mux_is_one_error_naming_it_and_the_fix(tmp_path):
    # A bringup before turtlebot3 2.2.6 subscribes plain Twist; the policy and twist_mux agree
    # on TwistStamped, so only the robot's own topic shows the mismatch.
    dom = domain()
    fake = start_fake(dom, tmp_path, '--lidar', 'lds01', '--twist')
    procs = start_setup(dom, tmp_path, True)
    policy = procs['policy']
    try:
        def errors():
            return [line for line in policy.stderr().splitlines() if '[ERROR]' in line]
        wait_for(lambda: any('/turtlebot3_node' in e for e in errors()), 15,
                 'the mismatch error', [fake, *procs.values()])
        time.sleep(2.5)  # two more graph checks: logged once
        lines = [e for e in errors() if '/turtlebot3_node' in e]
        assert len(lines) == 1, lines
        for needle in ('/cmd_vel', 'cmd_vel_policy', 'subscribes geometry_msgs/msg/Twist',
                       'enable_stamped_cmd_vel', 'use_stamped'):
            assert needle in lines[0], lines[0]
        assert fake.last['cmds'] == 0  # nothing reached the Twist-only base
    finally:
        for proc in procs.values():
            proc.stop()
        fake.stop()
