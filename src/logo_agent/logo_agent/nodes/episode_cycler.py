"""The episode cycler of ``logo record-demos``: goals and resets for a recording session.

    python -m logo_agent.nodes.episode_cycler PLAN.json --ros-args -r __ns:=/NS

For each episode of the plan (``task``, ``episodes``, ``seed``, optional fixed
``waypoints``, the sim node's ``mode``) it stops the robot (a goal at its own position), calls
``reset_simulation``, publishes a seeded waypoint (x_w ~ U[-1, 1], y_w = 1) on ``goal_pose``
and waits until the robot is within the task's tolerance, collides, leaves the boundary or the
episode's control periods have passed. It prints one JSON line with each episode's outcome.

With a lockstep sim (the default) the sim moves only on commands, so a bag is the same
whatever the machine's load: before the reset and before each goal the cycler waits until the
sim has stepped past the moment it acted (the policy node answers a new goal at once, with one
zero command when it is already there; a stop goal not answered within ``STOP_RETRY``
seconds goes out again) and then stood still for ``QUIET`` seconds. A fixed
pause instead let a slow answer to the stop arrive after the reset, which then stepped the
robot once from its start pose before the episode began (seen on a loaded machine: the first
of 30 recorded episodes differed). A realtime sim never stands still: there the cycler pauses
``QUIET`` seconds.
"""
import json
import sys
import time
from typing import Any, Callable, Dict, List, Optional

from demo_recorder.reader import yaw_from_quaternion
from geometry_msgs.msg import PoseStamped
from logo_agent.tasks import load_task_config
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.qos import qos_profile_sensor_data
from std_msgs.msg import Bool
from std_srvs.srv import Empty

#: Seconds the lockstep sim must stand still (no fresh odom) before the cycler moves on; a
#: realtime sim's pause instead.
QUIET = 0.3
#: Wall seconds without a step after which a lockstep episode counts as timed out: the policy
#: node has stopped the robot (the front stop, a stale sensor), and a lockstep sim, which
#: steps only on a command, would stand still until the episode's time could never run out.
#: Long enough for a loaded machine's slowest answer to a fresh odom.
STALL_SECONDS = 10.0
#: Seconds to wait for the sim to step and settle, after a stop goal or a reset.
SETTLE_TIMEOUT = 10.0
#: Seconds without a step after which the stop goal is sent again. The policy node answers
#: a goal at once, but its answer is lost while its cmd_vel publisher has not yet matched
#: the sim's subscription (discovery on a loaded machine, before the first episode), and a
#: lockstep sim without a command never moves again. Far above a normal answer (ms), so a
#: slow answer is not doubled.
STOP_RETRY = 2.0


def _newer(stamp: Any, than: Any) -> bool:
    """Whether the builtin_interfaces/Time ``stamp`` is later than ``than`` (None: any)."""
    return than is None or (stamp.sec, stamp.nanosec) > (than.sec, than.nanosec)


def cycle(plan_path: str, ros_args: List[str]) -> int:  # noqa: C901 - one linear script

    with open(plan_path, encoding='utf-8') as f:
        plan = json.load(f)
    cfg = load_task_config(plan['task'])
    rng = np.random.default_rng(int(plan['seed']))
    rclpy.init(args=['cycler', '--ros-args', *ros_args])
    node = rclpy.create_node('demo_cycler')
    lockstep = plan.get('mode', 'lockstep') == 'lockstep'
    state: Dict[str, Any] = {'pose': None, 'stamp': None, 'odoms': 0, 'collision': False,
                             'stepped': time.monotonic()}

    def on_odom(msg) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
        if _newer(msg.header.stamp, state['stamp']):
            state['stepped'] = time.monotonic()  # (a lockstep sim's idle republish is not)
        state.update(pose=(p.x, p.y, yaw), stamp=msg.header.stamp, odoms=state['odoms'] + 1)

    def on_collision(msg) -> None:
        state['collision'] = state['collision'] or bool(msg.data)

    node.create_subscription(Odometry, 'odom', on_odom, qos_profile_sensor_data)
    node.create_subscription(Bool, 'collision', on_collision, 10)
    goal_pub = node.create_publisher(PoseStamped, 'goal_pose', 10)
    reset = node.create_client(Empty, 'reset_simulation')

    def spin_until(predicate, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)
            if predicate():
                return True
        return False

    def publish_goal(x: float, y: float) -> None:
        msg = PoseStamped()
        msg.header.frame_id = 'odom'
        msg.header.stamp = state['stamp']  # sim time of the state the goal applies from
        msg.pose.position.x, msg.pose.position.y = float(x), float(y)
        msg.pose.orientation.w = 1.0
        goal_pub.publish(msg)

    def settle(since: Any, after: str, again: Optional[Callable[[], None]] = None) -> None:
        """Wait until the sim stepped past ``since`` (a stamp) and then stood still.

        ``again`` re-sends what should have stepped the sim while it has not, every
        STOP_RETRY s. Lockstep only (a realtime sim never stands still: there, pause
        ``QUIET`` seconds).
        """
        if not lockstep:
            spin_until(lambda: False, QUIET)
            return
        end = time.monotonic() + SETTLE_TIMEOUT
        while time.monotonic() < end:
            wait = min(STOP_RETRY, end - time.monotonic()) if again else end - time.monotonic()
            if spin_until(lambda: _newer(state['stamp'], since)
                          and time.monotonic() - state['stepped'] >= QUIET, wait):
                return
            if again is not None and not _newer(state['stamp'], since):
                again()
        raise RuntimeError(f'the sim did not step after {after} within '
                           f'{SETTLE_TIMEOUT:.0f} s (is the policy node answering goals?)')

    results = []
    try:
        if not reset.wait_for_service(timeout_sec=30.0):
            raise RuntimeError('reset_simulation service not available (is the sim up?)')
        if not spin_until(lambda: state['pose'] is not None and goal_pub.get_subscription_count()
                          >= 2, 30.0):
            raise RuntimeError('no odom, or the policy node and recorder are not subscribed '
                               'to goal_pose')
        fixed = plan.get('waypoints')
        count = len(fixed) if fixed else int(plan['episodes'])
        for episode in range(count):
            # Stop the robot where it is (a goal at its own position), then reset: the next
            # goal's tracking frame is anchored at the start pose, like the env's. Each only
            # once the sim has taken the step it causes and stands still (module docstring).
            since, here = state['stamp'], state['pose'][:2]
            publish_goal(*here)
            settle(since, 'the stop goal', again=lambda: publish_goal(*here))
            since = state['stamp']
            future = reset.call_async(Empty.Request())
            if not spin_until(future.done, 10.0):
                raise RuntimeError('reset_simulation did not answer within 10 s')
            settle(since, 'reset_simulation')
            if fixed:
                goal = (float(fixed[episode][0]), float(fixed[episode][1]))
            else:
                goal = (float(rng.uniform(*cfg.waypoint_x_range)), float(cfg.waypoint_y))
            state['collision'] = False
            start = state['odoms']
            publish_goal(*goal)
            outcome = 'timeout'

            def finished() -> bool:
                nonlocal outcome
                x, y, _ = state['pose']
                if (abs(x - goal[0]) <= cfg.goal_tolerance
                        and abs(y - goal[1]) <= cfg.goal_tolerance):
                    outcome = 'reached'
                elif state['collision']:
                    outcome = 'collision'
                elif abs(x) >= cfg.boundary or abs(y) >= cfg.boundary:
                    outcome = 'out_of_bounds'
                elif state['odoms'] - start >= cfg.max_steps or (
                        lockstep and time.monotonic() - state['stepped'] >= STALL_SECONDS):
                    outcome = 'timeout'
                else:
                    return False
                return True

            spin_until(finished, cfg.episode_seconds * 20 + 30.0)
            results.append({'goal': [float(goal[0]), float(goal[1])], 'outcome': outcome,
                            'steps': state['odoms'] - start})
        publish_goal(*state['pose'][:2])
        spin_until(lambda: False, QUIET)
    except (KeyboardInterrupt, RuntimeError) as exc:
        sys.stderr.write(f'cycler: {exc}\n')
        return 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(json.dumps({'episodes': len(results),
                      'reached': sum(r['outcome'] == 'reached' for r in results),
                      'results': results}))
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ros_args = argv[argv.index('--ros-args') + 1:] if '--ros-args' in argv else []
    if not argv or argv[0] == '--ros-args':
        sys.stderr.write('usage: python -m logo_agent.nodes.episode_cycler PLAN.json '
                         '[--ros-args ...]\n')
        return 2
    return cycle(argv[0], ros_args)


if __name__ == '__main__':
    sys.exit(main())
