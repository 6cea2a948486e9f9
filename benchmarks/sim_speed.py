#!/usr/bin/env python3
"""Simulator speed: real-time factors of BulletSim and the sim node, KinematicSim steps/s.

Measures, at a 10 Hz control period (0.1 s):
- ``bullet_lidar``: BulletSim in-process, 360-beam lidar on, obstacle world;
- ``bullet_no_lidar``: the same without the lidar;
- ``node_lockstep``: the ``sim`` node in lockstep mode (its own process, lidar on) driven from
  this process with rclpy: publish cmd_vel, wait for the odom and the scan of the next period;
- ``kinematic_n1`` / ``kinematic_n64``: KinematicSim robot-steps per second.
Real-time factor = simulated seconds / wall seconds. Also a breakdown of a BulletSim step
(physics, ray casts, the rest) and the machine load. Writes benchmarks/results/sim_speed.json
and .md and prints a table.

Usage (from the workspace root, after scripts/bootstrap; source scripts/env.sh)::

    OMP_NUM_THREADS=1 nice -n 10 python benchmarks/sim_speed.py [--seconds 300] [--quick]
"""
import argparse
import json
import os
from pathlib import Path
import platform
import random
import signal
import sys
import tempfile
import time
from typing import Any, Dict, List

# Loopback discovery and a random domain before anything imports rclpy (imported lazily below).
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 100)))
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ.setdefault('OMP_NUM_THREADS', '1')

from demo_recorder.recipe import sim_command, start_process, stop_processes  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / 'benchmarks' / 'results'
PERIOD = 0.1
TARGETS = {'bullet_lidar': 60.0, 'bullet_no_lidar': 150.0, 'node_lockstep': 25.0,
           'kinematic_n64': 1e6}


def commands(n: int, seed: int = 0) -> np.ndarray:
    """Piecewise-constant random commands within the Burger limits (change every 1 s)."""
    rng = np.random.default_rng(seed)
    blocks = rng.uniform([-0.1, -1.5], [0.22, 1.5], (n // 10 + 1, 2))
    return np.repeat(blocks, 10, axis=0)[:n]


def bench_bullet(lidar: bool, seconds: float, world: str = 'obstacle') -> Dict[str, Any]:
    from turtlebot_sim.bullet import BulletSim
    steps = int(round(seconds / PERIOD))
    sim = BulletSim(world=world, control_period=PERIOD, lidar=lidar, seed=0)
    cmds = commands(steps)
    episode = 200                       # 20 s episodes, as in the paper's tasks
    sim.reset()
    reset_time = 0.0
    cpu = time.process_time()
    start = time.perf_counter()
    for i in range(steps):
        if i and i % episode == 0:
            t = time.perf_counter()
            sim.reset()
            reset_time += time.perf_counter() - t
        sim.step(cmds[i][None])
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu
    resets = (steps - 1) // episode
    sim.close()
    return {'world': world, 'lidar': lidar, 'steps': steps, 'sim_seconds': steps * PERIOD,
            'wall_seconds': wall, 'rtf': steps * PERIOD / wall, 'cpu_seconds': cpu,
            'rtf_cpu': steps * PERIOD / cpu,
            'rtf_without_resets': steps * PERIOD / (wall - reset_time),
            'resets': resets, 'reset_ms': 1e3 * reset_time / max(resets, 1),
            'substeps': sim.substeps, 'physics_timestep': sim.physics_timestep}


def breakdown(steps: int = 300) -> Dict[str, float]:
    """Per control period: physics (substeps x stepSimulation), one lidar scan, the rest.

    The scan is the sim's closed-form cast; ``raytest_ms`` times PyBullet's ``rayTestBatch`` of
    the same 360 beams in the same world (what the sim cast before), for the ratio.
    """
    import pybullet
    from turtlebot_sim.bullet import BulletSim
    sim = BulletSim(world='obstacle', lidar=True, seed=0)
    sim.reset()
    cmds = commands(steps)
    t = time.perf_counter()
    for i in range(steps):
        sim.step(cmds[i][None])
    total = (time.perf_counter() - t) / steps
    cid = sim.physics_client
    t = time.perf_counter()
    for _ in range(steps * sim.substeps):
        pybullet.stepSimulation(physicsClientId=cid)
    physics = (time.perf_counter() - t) / steps
    origin = sim.state.pose[0]
    rot = np.eye(3)
    t = time.perf_counter()
    for _ in range(steps):
        sim._scan(np.array([origin[0], origin[1], 0.01]), rot)
    scan = (time.perf_counter() - t) / steps
    lidar = sim.robot.lidar
    sensor = np.array([origin[0], origin[1], 0.01]) + np.asarray(sim.robot.base_scan_offset)
    dirs = np.stack([np.cos(lidar.angles), np.sin(lidar.angles), np.zeros(len(lidar.angles))], 1)
    t = time.perf_counter()
    for _ in range(steps):
        hits = pybullet.rayTestBatch(sensor + lidar.range_min * dirs,
                                     sensor + lidar.range_max * dirs, physicsClientId=cid)
        np.fromiter((h[2] for h in hits), np.float64, count=len(hits))
    raytest = (time.perf_counter() - t) / steps
    sim.close()
    return {'step_ms': 1e3 * total, 'physics_ms': 1e3 * physics, 'lidar_ms': 1e3 * scan,
            'other_ms': 1e3 * max(total - physics - scan, 0.0), 'raytest_ms': 1e3 * raytest}


def bench_kinematic(num_robots: int, seconds: float) -> Dict[str, Any]:
    from turtlebot_sim.kinematic import KinematicSim
    sim = KinematicSim(num_robots=num_robots, control_period=PERIOD)
    sim.reset()
    cmd = np.tile([[0.2, 0.5]], (num_robots, 1))
    steps, start, cpu = 0, time.perf_counter(), time.process_time()
    while True:
        for _ in range(1000):
            sim.step(cmd)
        steps += 1000
        wall = time.perf_counter() - start
        if wall > seconds:
            break
    cpu = time.process_time() - cpu
    return {'num_robots': num_robots, 'steps': steps, 'wall_seconds': wall,
            'robot_steps_per_s': num_robots * steps / wall, 'steps_per_s': steps / wall,
            'robot_steps_per_cpu_s': num_robots * steps / cpu}


def bench_node(seconds: float) -> Dict[str, Any]:
    import psutil
    import rclpy
    from geometry_msgs.msg import TwistStamped  # the sim node's default, as on Jazzy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import LaserScan

    ns = '/bench%d' % os.getpid()
    log = tempfile.NamedTemporaryFile('w', suffix='.log', delete=False)
    proc = start_process(sim_command(ns, mode='lockstep', world='obstacle',
                                     publish_clock=False), log)
    rclpy.init()
    node = rclpy.create_node('sim_speed_client')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    latest = {'odom': -1, 'scan': -1}

    def stamp(msg: Any) -> int:
        return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec

    node.create_subscription(Odometry, ns + '/odom',
                             lambda m: latest.__setitem__('odom', stamp(m)),
                             qos_profile_sensor_data)
    node.create_subscription(LaserScan, ns + '/scan',
                             lambda m: latest.__setitem__('scan', stamp(m)),
                             qos_profile_sensor_data)
    pub = node.create_publisher(TwistStamped, ns + '/cmd_vel', 10)
    try:
        deadline = time.monotonic() + 30
        while (pub.get_subscription_count() == 0 or latest['odom'] < 0) \
                and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        if latest['odom'] < 0:
            raise RuntimeError('the sim node did not come up; log: %s' % log.name)
        steps = int(round(seconds / PERIOD))
        cmds = commands(steps)
        msg = TwistStamped()
        lost = 0
        latencies: List[float] = []
        sim_proc = psutil.Process(proc.pid)
        sim_cpu = sum(sim_proc.cpu_times()[:2])
        cpu = time.process_time()
        start = time.perf_counter()
        for i in range(steps):
            last = latest['odom']
            msg.twist.linear.x, msg.twist.angular.z = float(cmds[i][0]), float(cmds[i][1])
            t = time.perf_counter()
            pub.publish(msg)
            wait_until = time.monotonic() + 2.0
            while not (latest['odom'] > last and latest['scan'] >= latest['odom']):
                executor.spin_once(timeout_sec=0.01)
                if time.monotonic() > wait_until:     # a dropped best-effort message
                    lost += 1
                    break
            latencies.append(time.perf_counter() - t)
        wall = time.perf_counter() - start
        cpu = time.process_time() - cpu
        sim_cpu = sum(sim_proc.cpu_times()[:2]) - sim_cpu
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        stop_processes([proc], signal.SIGTERM)
        log.close()
    lat = np.array(latencies) * 1e3
    return {'steps': steps, 'sim_seconds': steps * PERIOD, 'wall_seconds': wall,
            'rtf': steps * PERIOD / wall, 'client_cpu_seconds': cpu, 'sim_cpu_seconds': sim_cpu,
            'rtf_cpu': steps * PERIOD / (cpu + sim_cpu),
            'round_trip_ms_median': float(np.median(lat)),
            'round_trip_ms_p95': float(np.percentile(lat, 95)), 'timeouts': lost}


def machine() -> Dict[str, Any]:
    model = ''
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    import pybullet  # noqa: F401
    return {'cpu': model, 'cores': os.cpu_count(), 'python': platform.python_version(),
            'numpy': np.__version__, 'niceness': os.nice(0),
            'load_average_1_5_15': list(os.getloadavg())}


def write_results(result: Dict[str, Any]) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    for name, text in (('sim_speed.json', json.dumps(result, indent=2) + '\n'),
                       ('sim_speed.md', table(result) + '\n')):
        tmp = RESULTS / (name + '.tmp')
        tmp.write_text(text)
        os.replace(tmp, RESULTS / name)


def table(result: Dict[str, Any]) -> str:
    r = result['results']
    rows = [
        ('BulletSim, 360-beam lidar, in-process', 'real-time factor', r['bullet_lidar']['rtf'],
         r['bullet_lidar']['rtf_cpu'], TARGETS['bullet_lidar']),
        ('BulletSim, no lidar, in-process', 'real-time factor', r['bullet_no_lidar']['rtf'],
         r['bullet_no_lidar']['rtf_cpu'], TARGETS['bullet_no_lidar']),
        ('sim node, lockstep, lidar, separate rclpy client', 'real-time factor',
         r['node_lockstep']['rtf'], r['node_lockstep']['rtf_cpu'], TARGETS['node_lockstep']),
        ('KinematicSim N=1', 'robot-steps/s', r['kinematic_n1']['robot_steps_per_s'],
         r['kinematic_n1']['robot_steps_per_cpu_s'], None),
        ('KinematicSim N=64', 'robot-steps/s', r['kinematic_n64']['robot_steps_per_s'],
         r['kinematic_n64']['robot_steps_per_cpu_s'], TARGETS['kinematic_n64']),
    ]
    lines = ['| benchmark | metric | wall clock | per CPU second | target | met (wall) |',
             '|---|---|---:|---:|---:|---|']

    def fmt(value: float) -> str:
        return '%.3g' % value if value >= 1e5 else '%.1f' % value

    for name, metric, value, per_cpu, target in rows:
        lines.append('| %s | %s | %s | %s | %s | %s |' % (
            name, metric, fmt(value), fmt(per_cpu),
            '-' if target is None else ('>= %g' % target),
            '-' if target is None else ('yes' if value >= target else 'NO')))
    b = result['breakdown']
    lines.append('')
    lines.append('BulletSim step (0.1 s, %d physics steps of %.4g s): %.3f ms = physics %.3f + '
                 'lidar %.3f + other %.3f (PyBullet rayTestBatch of the same beams: %.3f ms, '
                 '%.1fx the closed-form scan); reset %.1f ms. Node round trip median %.2f ms '
                 '(p95 %.2f).' % (r['bullet_lidar']['substeps'],
                                  r['bullet_lidar']['physics_timestep'], b['step_ms'],
                                  b['physics_ms'], b['lidar_ms'], b['other_ms'],
                                  b['raytest_ms'], b['raytest_ms'] / b['lidar_ms'],
                                  r['bullet_lidar']['reset_ms'],
                                  r['node_lockstep']['round_trip_ms_median'],
                                  r['node_lockstep']['round_trip_ms_p95']))
    m = result['machine']
    lines.append('Per CPU second: simulated seconds (or steps) per CPU second of the processes '
                 'involved (sim + client for the node), which the other jobs on a shared '
                 'machine disturb less than the wall clock.')
    lines.append('Machine: %s, %s cores, nice %s, load average before %s, after %s.' % (
        m['cpu'], m['cores'], m['niceness'],
        ' '.join('%.2f' % v for v in m['load_average_1_5_15']),
        ' '.join('%.2f' % v for v in result['load_average_after'])))
    return '\n'.join(lines)


def main(argv: List[str] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=300.0,
                        help='simulated seconds per BulletSim / node run (default 300)')
    parser.add_argument('--quick', action='store_true', help='short runs (smoke test)')
    args = parser.parse_args(argv)
    seconds = 5.0 if args.quick else args.seconds
    info = machine()
    results = {
        'bullet_lidar': bench_bullet(True, seconds),
        'bullet_no_lidar': bench_bullet(False, seconds),
        'kinematic_n1': bench_kinematic(1, 0.5 if args.quick else 3.0),
        'kinematic_n64': bench_kinematic(64, 0.5 if args.quick else 3.0),
        'node_lockstep': bench_node(seconds),
    }
    result = {'benchmark': 'sim_speed', 'control_period': PERIOD,
              'time': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()),
              'command': 'python benchmarks/sim_speed.py ' + ' '.join(argv or sys.argv[1:]),
              'machine': info, 'targets': TARGETS, 'results': results,
              'breakdown': breakdown(), 'load_average_after': list(os.getloadavg())}
    write_results(result)
    print(table(result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
