"""Deployment run: a shipped policy in the policy node drives the realtime sim node over ROS.

    python -m logo_agent.deploy POLICY.npz --out DIR [--waypoints x1 y1 x2 y2 ...]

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


def _watch_status(namespace: str, stop: threading.Event, status: Dict[str, Any]) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import String

    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    node = rclpy.create_node('deploy_watch', namespace=namespace, context=ctx)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(String, 'policy/status',
                             lambda m: status.update(json.loads(m.data)), latched)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    try:
        while not stop.is_set() and ctx.ok():
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def deploy(policy: str, waypoints: Sequence[Sequence[float]], work: Path,
           task: str = 'waypoint', timeout: float = 120.0) -> Dict[str, Any]:
    """Run the deployment; return {'path', 'waypoints', 'reached', 'reason', 'seconds', ...}."""
    from demo_recorder.reader import iter_aligned_samples, TopicNames
    from demo_recorder.recipe import last_line, RecorderProcess, stop_processes
    from logo_agent.record_demos import _node_command
    from logo_agent.tasks import load_task_config

    cfg = load_task_config(task)
    work = Path(work)
    result_path = work / 'deployment.json'
    if result_path.is_file():
        with open(result_path, encoding='utf-8') as f:
            done = json.load(f)
        if done.get('policy') == os.path.abspath(policy) and done.get('mtime') == \
                os.path.getmtime(policy) and done.get('waypoints') == [list(map(float, w))
                                                                       for w in waypoints]:
            return done
    bag = work / 'bag'
    if bag.exists():
        shutil.rmtree(bag)
    work.mkdir(parents=True, exist_ok=True)
    namespace = f'/deploy_{os.getpid()}'
    flat = '[' + ', '.join(f'{float(v)}' for w in waypoints for v in w[:2]) + ']'
    sim = _node_command('turtlebot_sim.sim_node', namespace, {
        'mode': 'realtime', 'world': cfg.world, 'lidar': cfg.uses_lidar,
        'publish_clock': False, 'cmd_vel_stamped': True})
    pol = _node_command('logo_agent.nodes.policy_node', namespace, {
        'task': task, 'checkpoint': os.path.abspath(policy), 'trigger': 'timer',
        'control_rate': 10.0, 'cmd_vel_stamped': True, 'waypoints': flat})
    topics = ['odom', 'cmd_vel'] + (['scan'] if cfg.uses_lidar else [])
    types = {f'{namespace}/odom': 'nav_msgs/msg/Odometry',
             f'{namespace}/cmd_vel': 'geometry_msgs/msg/TwistStamped'}
    if cfg.uses_lidar:
        types[f'{namespace}/scan'] = 'sensor_msgs/msg/LaserScan'
    status: Dict[str, Any] = {}
    stop = threading.Event()
    watcher = threading.Thread(target=_watch_status, args=(namespace, stop, status),
                               daemon=True)
    procs: List[subprocess.Popen] = []
    logs: List[Any] = []
    recorder = RecorderProcess(bag, topics=topics, topic_types=types, namespace=namespace)
    t0 = time.monotonic()
    try:
        recorder.wait_subscribed([f'{namespace}/{t}' for t in topics], timeout=30)
        watcher.start()
        for command in (sim, pol):
            logs.append(tempfile.TemporaryFile(mode='w+'))
            procs.append(subprocess.Popen(command, stdout=subprocess.DEVNULL,
                                          stderr=logs[-1], text=True))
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
        stop.set()
        for log in logs:
            log.close()
    path, moving = [], 0
    for sample in iter_aligned_samples(bag, TopicNames(namespace=namespace.strip('/')),
                                       alignment='header'):
        path.append([float(sample.pose[0]), float(sample.pose[1])])
        moving += int(abs(sample.command[0]) > 0 or abs(sample.command[1]) > 0)
    result = {
        'policy': os.path.abspath(policy), 'mtime': os.path.getmtime(policy),
        'waypoints': [list(map(float, w)) for w in waypoints], 'mode': 'realtime',
        'reached': int(final.get('goal_index', 0)), 'reason': final.get('reason'),
        'wall_seconds': seconds, 'commands': len(path), 'driving_commands': moving,
        'path': path, 'bag': str(bag),
        'final_error': (math.hypot(path[-1][0] - waypoints[-1][0],
                                   path[-1][1] - waypoints[-1][1]) if path else None),
    }
    tmp = result_path.with_suffix('.tmp')
    with open(tmp, 'w', encoding='utf-8') as f:
        json.dump(result, f)
    os.replace(tmp, result_path)
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='python -m logo_agent.deploy',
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
