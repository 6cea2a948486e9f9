"""Recording throughput of ``demo_recorder record`` with 360-beam scans.

A publisher in this process sends nav_msgs/Odometry and 360-beam sensor_msgs/LaserScan
with sensor-data QoS (best effort, as Gazebo and the LDS-01 driver do) at multiples of
a TurtleBot3's 30 Hz odom + 5 Hz scan; the recorder runs as its own process. For each
rate and storage plugin we count what reached the bag (drops = published - recorded)
and report recorded messages/s and MB/s, and the recorder's CPU use.

    python benchmarks/record_throughput.py [--seconds 5] [--scales 1 10 100 300]

Writes benchmarks/results/record_throughput.json and prints a table.
"""
import argparse
import json
import os
import platform
import random
import sys
import tempfile
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 100)))
os.environ.setdefault('OMP_NUM_THREADS', '1')

from demo_recorder.bagio import iter_raw_messages  # noqa: E402
from demo_recorder.recipe import RecorderProcess  # noqa: E402
import psutil  # noqa: E402
import rclpy  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402

ODOM_HZ, SCAN_HZ = 30.0, 5.0
RESULT = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'results',
                      'record_throughput.json')


def run_case(node, publishers, messages, storage: str, scale: float, seconds: float,
             workdir: str) -> dict:
    bag = os.path.join(workdir, f'{storage}_x{scale:g}')
    recorder = RecorderProcess(bag, storage=storage, topics=['odom', 'scan'])
    try:
        recorder.wait_subscribed(['odom', 'scan'], timeout=30)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not all(
                p.get_subscription_count() for p in publishers.values()):
            rclpy.spin_once(node, timeout_sec=0.05)
        time.sleep(0.5)
        proc = psutil.Process(recorder.process.pid)
        proc.cpu_percent()
        odom_period, scan_period = 1.0 / (ODOM_HZ * scale), 1.0 / (SCAN_HZ * scale)
        sent = {'odom': 0, 'scan': 0}
        start = time.monotonic()
        next_odom = next_scan = start
        while True:
            now = time.monotonic()
            if now - start >= seconds:
                break
            if now >= next_odom:
                publishers['odom'].publish(messages['odom'])
                sent['odom'] += 1
                next_odom += odom_period
            if now >= next_scan:
                publishers['scan'].publish(messages['scan'])
                sent['scan'] += 1
                next_scan += scan_period
            wait = min(next_odom, next_scan) - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        elapsed = time.monotonic() - start
        cpu = proc.cpu_percent()
        time.sleep(0.5)
    finally:
        status = recorder.stop()
    counts = {'odom': 0, 'scan': 0}
    payload = 0
    for topic, _, _, raw, _ in iter_raw_messages(bag):
        counts[topic.lstrip('/')] += 1
        payload += len(raw)
    published = sent['odom'] + sent['scan']
    recorded = counts['odom'] + counts['scan']
    return {
        'storage': storage, 'scale': scale,
        'odom_hz': ODOM_HZ * scale, 'scan_hz': SCAN_HZ * scale, 'seconds': round(elapsed, 3),
        'published': published, 'recorded': recorded, 'drops': published - recorded,
        'published_by_topic': sent, 'recorded_by_topic': counts,
        'messages_per_s': round(recorded / elapsed, 1),
        'mb_per_s': round(payload / elapsed / 1e6, 3),
        'recorder_cpu_percent': round(cpu, 1), 'recorder_exit': status,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seconds', type=float, default=5.0)
    parser.add_argument('--scales', type=float, nargs='+', default=[1, 10, 100, 300])
    parser.add_argument('--storages', nargs='+', default=['mcap', 'sqlite3'])
    options = parser.parse_args()

    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import LaserScan
    rclpy.init()
    node = rclpy.create_node('throughput_publisher')
    publishers = {'odom': node.create_publisher(Odometry, 'odom', qos_profile_sensor_data),
                  'scan': node.create_publisher(LaserScan, 'scan', qos_profile_sensor_data)}
    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = 'odom', 'base_footprint'
    odom.pose.pose.orientation.w = 1.0
    scan = LaserScan()
    scan.header.frame_id = 'base_scan'
    scan.angle_increment, scan.range_min, scan.range_max = 0.017453292, 0.12, 3.5
    scan.ranges = [1.0 + 0.001 * i for i in range(360)]
    results = []
    try:
        with tempfile.TemporaryDirectory() as workdir:
            for storage in options.storages:
                for scale in options.scales:
                    results.append(run_case(node, publishers, {'odom': odom, 'scan': scan},
                                            storage, scale, options.seconds, workdir))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    report = {
        'benchmark': 'record_throughput',
        'machine': {'cpus': os.cpu_count(), 'platform': platform.platform(),
                    'python': sys.version.split()[0]},
        'baseline': f'TurtleBot3: {ODOM_HZ:g} Hz odom + {SCAN_HZ:g} Hz 360-beam scan',
        'command': 'python benchmarks/record_throughput.py ' + ' '.join(sys.argv[1:]),
        'results': results,
    }
    os.makedirs(os.path.dirname(RESULT), exist_ok=True)
    tmp = RESULT + '.tmp'
    with open(tmp, 'w') as stream:
        json.dump(report, stream, indent=2)
    os.replace(tmp, RESULT)
    header = (f'{"storage":8} {"x TB3":>6} {"odom Hz":>8} {"scan Hz":>8} {"sent":>7} '
              f'{"drops":>6} {"msg/s":>8} {"MB/s":>7} {"rec CPU%":>8}')
    print(header)
    print('-' * len(header))
    for r in results:
        print(f'{r["storage"]:8} {r["scale"]:6g} {r["odom_hz"]:8g} {r["scan_hz"]:8g} '
              f'{r["published"]:7d} {r["drops"]:6d} {r["messages_per_s"]:8.1f} '
              f'{r["mb_per_s"]:7.3f} {r["recorder_cpu_percent"]:8.1f}')
    print(f'wrote {RESULT}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
