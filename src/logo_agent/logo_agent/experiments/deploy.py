"""Deployment run: a shipped policy in the policy node drives the realtime sim node over ROS.

    python -m logo_agent.experiments.deploy POLICY.npz --out DIR [--waypoints x1 y1 x2 y2 ...]

Starts ``turtlebot_sim.sim_node`` (mode realtime: the simulation runs on its own clock at
the control period whether or not commands arrive), ``logo_agent.nodes.policy_node``
(timer trigger at 10 Hz, the waypoint list as its ``waypoints`` parameter) and the recorder
on a private namespace; waits until the policy node reports ``goal reached`` (or the
timeout); writes the bag ``DIR/bag`` and the driven path ``DIR/deployment.json`` (the odom
pose at every command, read back from the bag).
"""
import argparse
import json
import math
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from typing import Any, Dict, List, Sequence

from demo_recorder.reader import iter_aligned_samples, TopicNames
from demo_recorder.recipe import (
    last_line, node_command, RecorderProcess, start_process, stop_processes,
)
from logo_agent.core.fileio import file_digest, write_json
from logo_agent.tasks import load_task_config


def _follow_status(stream, status: Dict[str, Any]) -> None:
    """Merge every JSON line the status echo prints into ``status``."""
    for line in stream:
        try:
            status.update(json.loads(line))
        except ValueError:
            continue


def deploy(policy: str, waypoints: Sequence[Sequence[float]], work: Path,
           task: str = 'waypoint', timeout: float = 120.0) -> Dict[str, Any]:
    """Run the deployment; return {'path', 'waypoints', 'reached', 'reason', 'seconds', ...}."""
    cfg = load_task_config(task)
    work = Path(work)
    result_path = work / 'deployment.json'
    if result_path.is_file():
        with open(result_path, encoding='utf-8') as f:
            done = json.load(f)
        if done.get('sha256') == file_digest(policy) and done.get('waypoints') == [
                list(map(float, w)) for w in waypoints]:
            return done
    bag = work / 'bag'
    if bag.exists():
        shutil.rmtree(bag)
    work.mkdir(parents=True, exist_ok=True)
    namespace = f'/deploy_{os.getpid()}'
    flat = '[' + ', '.join(f'{float(v)}' for w in waypoints for v in w[:2]) + ']'
    # The waypoints are odom positions of a robot started in the task's frame.
    sim = node_command('turtlebot_sim.sim_node', namespace, {
        'mode': 'realtime', 'world': cfg.world, 'lidar': cfg.uses_lidar,
        'publish_clock': False, 'cmd_vel_stamped': True, 'start_pose': list(cfg.start_pose)})
    pol = node_command('logo_agent.nodes.policy_node', namespace, {
        'task': task, 'checkpoint': os.path.abspath(policy), 'trigger': 'timer',
        'control_rate': 10.0, 'cmd_vel_stamped': True, 'waypoints': flat})
    topics = ['odom', 'cmd_vel'] + (['scan'] if cfg.uses_lidar else [])
    types = {f'{namespace}/odom': 'nav_msgs/msg/Odometry',
             f'{namespace}/cmd_vel': 'geometry_msgs/msg/TwistStamped'}
    if cfg.uses_lidar:
        types[f'{namespace}/scan'] = 'sensor_msgs/msg/LaserScan'
    echo = node_command('logo_agent.nodes.status_echo', namespace, {})
    status: Dict[str, Any] = {}
    procs: List[subprocess.Popen] = []
    logs: List[Any] = []
    recorder = RecorderProcess(bag, topics=topics, topic_types=types, namespace=namespace)
    t0 = time.monotonic()
    try:
        recorder.wait_subscribed([f'{namespace}/{t}' for t in topics], timeout=30)
        for command in (echo, sim, pol):
            logs.append(tempfile.TemporaryFile(mode='w+'))
            procs.append(start_process(command, logs[-1], capture_stdout=command is echo))
        threading.Thread(target=_follow_status, args=(procs[0].stdout, status),
                         daemon=True).start()
        deadline = time.monotonic() + timeout
        while status.get('reason') != 'goal reached' and time.monotonic() < deadline:
            for proc, log in zip(procs, logs):
                if proc.poll() is not None:
                    raise RuntimeError(f'deployment node exited with {proc.returncode}: '
                                       f'{last_line(log)}')
            time.sleep(0.1)
        seconds = time.monotonic() - t0
        final = dict(status)  # before shutdown turns it into 'odom stale'
    finally:
        stop_processes(procs)
        recorder.stop()
        for log in logs:
            log.close()
    path, moving = [], 0
    for sample in iter_aligned_samples(bag, TopicNames(namespace=namespace.strip('/')),
                                       alignment='header'):
        path.append([float(sample.pose[0]), float(sample.pose[1])])
        moving += int(abs(sample.command[0]) > 0 or abs(sample.command[1]) > 0)
    result = {
        'policy': os.path.abspath(policy), 'sha256': file_digest(policy),
        'waypoints': [list(map(float, w)) for w in waypoints], 'mode': 'realtime',
        'reached': int(final.get('goal_index', 0)), 'reason': final.get('reason'),
        'wall_seconds': seconds, 'commands': len(path), 'driving_commands': moving,
        'path': path, 'bag': str(bag),
        'final_error': (math.hypot(path[-1][0] - waypoints[-1][0],
                                   path[-1][1] - waypoints[-1][1]) if path else None),
    }
    write_json(result_path, result)
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='python -m logo_agent.experiments.deploy',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('policy')
    parser.add_argument('--out', required=True)
    parser.add_argument('--task', default='waypoint')
    parser.add_argument('--waypoints', type=float, nargs='+',
                        default=[0.5, 1.0, -0.3, 1.9, 0.6, 2.6])
    args = parser.parse_args(argv)
    wps = list(zip(args.waypoints[0::2], args.waypoints[1::2]))
    result = deploy(args.policy, wps, Path(args.out), args.task)
    print(json.dumps({k: v for k, v in result.items() if k != 'path'}))
    return 0


if __name__ == '__main__':
    sys.exit(main())
