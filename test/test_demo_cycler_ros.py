"""The episode cycler of ``logo record-demos`` against a lockstep sim node and a slow driver.

A lockstep sim moves only on commands, so a recording is the same on any machine as long as
every command lands in the episode it belongs to. Here the driver (a stand-in for the policy
node, in this process) answers a goal at the robot's own position, the cycler's stop before
each reset, only after 0.45 s, longer than the cycler once paused. That zero must still step
the sim before the reset: were it applied after, the robot would take one more step from its
start pose before the next episode, and the recorded episode would start from another state.
"""
import json
import os
import subprocess
import sys
import threading
import time

from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

pytestmark = pytest.mark.ros

#: How long the driver takes to answer a goal it has already reached [s].
SLOW_STOP = 0.45
TOLERANCE = 0.05
GOAL = (1.0, 0.0)   # straight ahead of the task's start, the origin facing +x


class SlowStopDriver:
    """Drive straight at the goal, one command per fresh odom; answer a reached goal late.

    Like the policy node with ``trigger: odom``: TwistStamped commands stamped with the odom
    they answer, and a new goal answered at once, here unless it is already reached. On
    arrival it sends nothing (the lockstep sim then waits), so the one command after an
    episode is the late answer to the cycler's stop. Keeps the timeline of the fresh odoms
    and the goals it saw.
    """

    def __init__(self, node, lose_first_stop: bool = False) -> None:
        self.node, self.lock = node, threading.Lock()
        #: Send nothing for the first reached goal, as a policy node whose cmd_vel publisher
        #: has not yet matched the sim's subscription loses its answer.
        self.lose_first_stop = lose_first_stop
        self.stamp, self.pose, self.goal, self.driving = None, None, None, False
        self.timeline, self.timers = [], []
        self.pub = node.create_publisher(TwistStamped, 'cmd_vel', 10)
        node.create_subscription(Odometry, 'odom', self.on_odom, 50)  # reliable: every step
        node.create_subscription(PoseStamped, 'goal_pose', self.on_goal, 10)

    def reached(self) -> bool:
        return all(abs(p - g) <= TOLERANCE for p, g in zip(self.pose, self.goal))

    def send(self, v: float) -> None:
        msg = TwistStamped()
        if self.stamp is not None:  # (no odom yet: stamped 0, as the policy node does)
            msg.header.stamp = self.stamp
        msg.twist.linear.x = v
        self.pub.publish(msg)

    def on_odom(self, msg) -> None:
        stamp = msg.header.stamp
        if self.stamp is not None and \
                (stamp.sec, stamp.nanosec) <= (self.stamp.sec, self.stamp.nanosec):
            return  # the lockstep sim's idle republish
        with self.lock:
            self.stamp = stamp
            self.pose = (msg.pose.pose.position.x, msg.pose.pose.position.y)
            self.timeline.append(('odom', stamp.sec + stamp.nanosec * 1e-9, self.pose))
            if self.driving:
                self.driving = not self.reached()
                if self.driving:
                    self.send(0.2)

    def on_goal(self, msg) -> None:
        with self.lock:
            self.goal = (msg.pose.position.x, msg.pose.position.y)
            self.timeline.append(('goal', None, self.goal))
            if self.reached():
                self.driving = False
                if self.lose_first_stop:
                    self.lose_first_stop = False
                    return
                self.timers.append(threading.Timer(SLOW_STOP, self.late_stop))
                self.timers[-1].start()
            else:
                self.driving = True
                self.send(0.2)

    def late_stop(self) -> None:
        with self.lock:
            self.send(0.0)

    def close(self) -> None:
        """Let the late answers still pending go out (none after the node is gone)."""
        for timer in self.timers:
            timer.join()


@pytest.fixture(params=[False])
def session(request, tmp_path):
    from demo_recorder.recipe import node_command, start_process, stop_processes
    from logo_agent.tasks import load_task_config

    namespace = f'/cycler_{os.getpid()}'
    plan = tmp_path / 'plan.json'
    plan.write_text(json.dumps({'task': 'waypoint', 'episodes': 2, 'seed': 0,
                                'waypoints': [list(GOAL), list(GOAL)], 'mode': 'lockstep'}))
    sim = start_process(node_command('turtlebot_sim.sim_node', namespace, {
        'mode': 'lockstep', 'world': 'empty', 'lidar': False, 'publish_clock': False,
        'cmd_vel_stamped': True, 'start_pose': list(load_task_config('waypoint').start_pose)}),
        tmp_path / 'sim.log')
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('slow_driver', namespace=namespace, context=context)
    driver = SlowStopDriver(node, lose_first_stop=request.param)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    procs = [sim]
    try:
        # As record-demos starts the cycler once the recorder hears the sim: the driver has
        # the robot's pose before any goal (the lockstep sim republishes its idle state).
        deadline = time.monotonic() + 30.0
        while driver.pose is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert driver.pose is not None, 'no odom from the sim node'
        # The cycler waits for two goal_pose subscribers (the policy node and the recorder).
        probe = node.create_subscription(PoseStamped, 'goal_pose', lambda msg: None, 10)
        cycler = start_process([sys.executable, '-m', 'logo_agent.nodes.episode_cycler',
                                str(plan), '--ros-args', '-r', f'__ns:={namespace}'],
                               tmp_path / 'cycler.log', capture_stdout=True)
        procs.append(cycler)
        try:
            out, _ = cycler.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            cycler.kill()
            pytest.fail(f'the cycler did not finish its two episodes; the driver saw '
                        f'{driver.timeline[-12:]}')
        assert cycler.returncode == 0, (tmp_path / 'cycler.log').read_text()[-2000:]
        time.sleep(0.2)
        node.destroy_subscription(probe)
        yield json.loads(out.strip().splitlines()[-1]), driver
    finally:
        driver.close()
        stop_processes(procs)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_a_late_stop_still_steps_the_sim_before_the_reset(session):
    summary, driver = session
    assert [r['outcome'] for r in summary['results']] == ['reached', 'reached']
    with driver.lock:
        timeline = list(driver.timeline)
    goals = [i for i, event in enumerate(timeline) if event[0] == 'goal']
    # stop, episode 1's goal, stop, episode 2's goal, the final stop
    assert len(goals) == 5, timeline
    between = [event for event in timeline[goals[2] + 1:goals[3]] if event[0] == 'odom']
    # The late zero's step at the goal, then the reset's odom at the start pose, and no other
    # step before episode 2 begins (were the zero applied after the reset, the robot would
    # step once more at the start pose, and no odom would show it at the goal).
    assert len(between) == 2, between
    (_, _, at_goal), (_, _, at_start) = between
    assert abs(at_goal[0] - GOAL[0]) <= 2 * TOLERANCE, between
    assert abs(at_start[0]) < 1e-3 and abs(at_start[1]) < 1e-3, between


@pytest.mark.parametrize('session', [True], indirect=True)
def test_a_lost_answer_to_the_first_stop_is_asked_again(session):
    summary, driver = session
    assert [r['outcome'] for r in summary['results']] == ['reached', 'reached']
    with driver.lock:
        goals = [event[2] for event in driver.timeline if event[0] == 'goal']
    assert goals[0] == goals[1] != GOAL  # the stop goal, sent again
    assert goals.count(GOAL) == 2, goals
