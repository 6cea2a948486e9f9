"""Record demonstration bags: a policy node drives the sim node while the recorder records.

    logo record-demos --task waypoint --episodes 20 --out demos/waypoint [--policy P]

Processes (all on a private namespace, loopback discovery inherited from the caller):

* ``turtlebot_sim.sim_node`` in lockstep mode (the task's world; lidar for the obstacle
  task; TwistStamped commands), so recording runs as fast as the nodes answer;
* ``logo_agent.nodes.policy_node`` with the shipped behavior policy (``trigger: odom``,
  TwistStamped commands stamped with the odom they answer: the bag aligns exactly);
* ``demo_recorder.record_node`` (through :class:`demo_recorder.recipe.RecorderProcess`);
* the episode cycler (``python -m logo_agent.nodes.episode_cycler``): for each
  episode it stops the robot (a goal at its own position), resets the simulation, publishes
  a seeded waypoint (x_w ~ U[-1, 1], y_w = 1) on ``goal_pose`` and waits until the robot is
  within the task's tolerance, collides, leaves the boundary or the episode's 200 control
  periods have passed.

The bag then reads as a dataset with ``logo_agent.core.demos.load_demonstrations(bag,
task=TASK)`` (or as ``guidance.path`` of ``logo train``).
"""
import argparse
import json
import logging
import os
import subprocess
import sys
import tempfile
import time
from typing import Any, Dict, List, Optional

from demo_recorder.recipe import (
    last_line, node_command, RecorderProcess, start_process, stop_processes,
)
from logo_agent.core.paths import pretrained
from logo_agent.tasks import load_task_config


LOG = logging.getLogger(__name__)


class RecordError(RuntimeError):
    """Recording failed (one-line message)."""


def record_demos(out: str, task: str = 'waypoint', episodes: int = 20, seed: int = 0,
                 policy: Optional[str] = None, storage: str = 'mcap',
                 timeout: float = 600.0, waypoints: Optional[List[List[float]]] = None,
                 mode: str = 'lockstep', front_stop: bool = True,
                 world: Optional[str] = None) -> Dict[str, Any]:
    """Record ``episodes`` episodes into the bag ``out``; return the cycler's summary.

    ``waypoints`` fixes the goals (odom frame) instead of drawing them from ``seed``;
    ``mode`` 'realtime' runs the sim node in real time (the policy then runs on a timer).
    ``front_stop`` False sets the policy node's ``stop_distance`` to 0, so the bag holds the
    policy's own commands (a behavior that drives into an obstacle then collides, and the
    episode ends) instead of the node's safety edits of them (waiting and turning on the
    spot in front of the obstacle). ``world`` records in that turtlebot_sim world instead of
    the task's (the obstacle task's behavior policy, which never saw the cylinder, drives as
    it learned in the world without it; the bag's observations then carry that world's
    lidar, which a censored demonstration set drops).
    """
    cfg = load_task_config(task)
    if os.path.exists(out):
        raise RecordError(f'{out} exists: choose a new output path (bags are never '
                          'overwritten)')
    policy = policy or str(pretrained(f'{cfg.name}_behavior.npz'))
    if not os.path.exists(policy):
        raise RecordError(f'{policy}: no such policy')
    namespace = f'/demo_{os.getpid()}_{int(time.monotonic() * 1000) % 100000}'
    lidar = cfg.uses_lidar
    # The bag's odom poses are read as task-frame poses: start the robot in the task's frame.
    sim = node_command('turtlebot_sim.sim_node', namespace, {
        'mode': mode, 'world': world or cfg.world, 'lidar': lidar, 'publish_clock': False,
        'cmd_vel_stamped': True, 'start_pose': list(cfg.start_pose)})
    trigger = {'trigger': 'odom'} if mode == 'lockstep' else {'trigger': 'timer',
                                                              'control_rate': 10.0}
    pol = node_command('logo_agent.nodes.policy_node', namespace, {
        'task': task, 'checkpoint': os.path.abspath(policy), 'cmd_vel_stamped': True,
        'sensor_timeout': 1.0, **trigger, **({} if front_stop else {'stop_distance': 0.0})})
    plan = tempfile.NamedTemporaryFile('w', suffix='.json', delete=False)
    json.dump({'task': task, 'episodes': episodes, 'seed': seed, 'waypoints': waypoints,
               'mode': mode}, plan)
    plan.close()
    cycler = [sys.executable, '-m', 'logo_agent.nodes.episode_cycler', plan.name,
              '--ros-args', '-r', f'__ns:={namespace}']
    topics = ['odom', 'cmd_vel', 'goal_pose'] + (['scan'] if lidar else [])
    types = {f'{namespace}/odom': 'nav_msgs/msg/Odometry',
             f'{namespace}/cmd_vel': 'geometry_msgs/msg/TwistStamped',
             f'{namespace}/goal_pose': 'geometry_msgs/msg/PoseStamped'}
    if lidar:
        types[f'{namespace}/scan'] = 'sensor_msgs/msg/LaserScan'
    procs: List[subprocess.Popen] = []
    logs: List[Any] = []
    summary: Dict[str, Any] = {}
    recorder = RecorderProcess(out, storage=storage, topics=topics, topic_types=types,
                               namespace=namespace)
    try:
        recorder.wait_subscribed([f'{namespace}/{t}' for t in topics], timeout=30)
        for command in (sim, pol, cycler):
            if command is cycler:
                # Episodes begin once the recorder receives the sim's odom (the lockstep sim
                # republishes its idle state). The waiting policy node sent its one stop and
                # is silent until the cycler's first goal, by which time discovery is done.
                try:
                    recorder.wait_receiving([f'{namespace}/odom'], timeout=30)
                except TimeoutError as exc:
                    raise RecordError(str(exc).splitlines()[0]) from None
            logs.append(tempfile.TemporaryFile(mode='w+'))
            procs.append(start_process(command, logs[-1], capture_stdout=command is cycler))
        deadline = time.monotonic() + timeout
        while procs[2].poll() is None:
            for command, proc, log in zip((sim, pol), procs[:2], logs[:2]):
                if proc.poll() is not None:
                    raise RecordError(f'{command[2]} exited with {proc.returncode}: '
                                      f'{last_line(log)}')
            if time.monotonic() > deadline:
                raise RecordError(f'recording did not finish within {timeout:.0f} s')
            time.sleep(0.1)
        output = procs[2].stdout.read().strip().splitlines()
        if procs[2].returncode != 0 or not output:
            raise RecordError(f'episode cycler failed ({procs[2].returncode}): '
                              f'{last_line(logs[2])}')
        summary = json.loads(output[-1])
    finally:
        stop_processes(procs)
        status = recorder.stop()
        for log in logs:
            log.close()
        os.unlink(plan.name)
    if status != 0:
        raise RecordError(f'recorder exited with {status}: {recorder.log.splitlines()[-1:]}')
    summary.update(out=os.path.abspath(out), policy=os.path.abspath(policy), task=task,
                   world=world or cfg.world)
    return summary


def main(argv: Optional[List[str]] = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog='python -m logo_agent.experiments.record_demos')
    add_arguments(parser)
    args = parser.parse_args(argv)
    print(json.dumps(run_cli(args)))
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``logo record-demos``."""
    parser.add_argument('--task', default='waypoint', help='waypoint or obstacle')
    parser.add_argument('--episodes', type=int, default=20, help='episodes (default 20)')
    parser.add_argument('--out', required=True, help='output bag directory (must not exist)')
    parser.add_argument('--policy', help='behavior policy (default: the shipped one)')
    parser.add_argument('--seed', type=int, default=0, help='seed of the waypoint draw')
    parser.add_argument('--storage', default='mcap', choices=('mcap', 'sqlite3'))
    parser.add_argument('--timeout', type=float, default=600.0, help='overall limit [s]')
    parser.add_argument('--no-front-stop', dest='front_stop', action='store_false',
                        help="record the policy's own commands: the policy node's front stop "
                        'off (stop_distance 0)')
    parser.add_argument('--world', help='turtlebot_sim world to record in (default: the '
                        "task's; e.g. empty for a behavior policy that never saw the "
                        'obstacle)')


def run_cli(args: argparse.Namespace) -> Dict[str, Any]:
    """Run ``logo record-demos`` from parsed arguments."""
    if args.episodes < 1:
        raise RecordError(f'--episodes must be >= 1, got {args.episodes}')
    return record_demos(args.out, args.task, args.episodes, args.seed, args.policy,
                        args.storage, args.timeout, front_stop=args.front_stop,
                        world=args.world)


if __name__ == '__main__':
    sys.exit(main())
