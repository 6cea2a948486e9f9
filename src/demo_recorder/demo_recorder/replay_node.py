"""``ros2 run demo_recorder replay BAG``: publish a bag's messages with their original timing.

Raw CDR goes out unchanged (no deserialisation), each topic with the first QoS
profile its publisher offered when it was recorded. Options: ``--rate`` scales
time, ``--loop`` repeats, ``--remap FROM=TO`` renames topics, ``--clock HZ``
publishes the playback time on ``/clock`` (rosgraph_msgs/Clock) for nodes with
``use_sim_time``, ``--topics`` selects topics.
"""
import argparse
from pathlib import Path
import sys
import time
from typing import Dict, List, Optional, Tuple

from demo_recorder.bagio import iter_raw_messages
from demo_recorder.node_skeleton import node_args, run_node
from demo_recorder.reader import _jazzy_typestore, _open_reader, BagError
from demo_recorder.record_node import import_message_type
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='ros2 run demo_recorder replay',
        description='Publish the messages of a rosbag2 with their original timing.')
    parser.add_argument('bag', help='rosbag2 directory (or .mcap/.db3 file)')
    parser.add_argument('-r', '--rate', type=float, default=1.0,
                        help='playback speed factor (default 1.0)')
    parser.add_argument('-l', '--loop', action='store_true', help='repeat until stopped')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC',
                        help='replay only these topics (default: all)')
    parser.add_argument('--remap', action='append', default=[], metavar='FROM=TO',
                        help='publish topic FROM as TO (repeatable); ROS remapping '
                             '(--ros-args -r FROM:=TO) works too')
    parser.add_argument('--clock', type=float, nargs='?', const=100.0, default=0.0,
                        metavar='HZ', help='publish /clock at HZ (default 100 when given)')
    parser.add_argument('--delay', type=float, default=0.0,
                        help='seconds to wait after creating publishers (discovery)')
    parser.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='SECONDS',
                        help='wait up to SECONDS until every topic has a subscriber')
    return parser


def parse_remaps(entries: List[str]) -> Dict[str, str]:
    """Parse ``['/a=/b']`` into ``{'/a': '/b'}`` (ValueError naming a malformed entry)."""
    remaps = {}
    for entry in entries:
        source, sep, target = entry.partition(':=' if ':=' in entry else '=')
        if not sep or not source or not target:
            raise ValueError(f'--remap: expected FROM=TO, got {entry!r}')
        remaps['/' + source.lstrip('/')] = '/' + target.lstrip('/')
    return remaps


def _qos_profile(offered):
    """Build an rclpy QoSProfile matching the first offered profile (else reliable)."""
    reliability = ReliabilityPolicy.RELIABLE
    durability = DurabilityPolicy.VOLATILE
    if offered:
        first = offered[0]
        if first.reliability.name == 'BEST_EFFORT':
            reliability = ReliabilityPolicy.BEST_EFFORT
        if first.durability.name == 'TRANSIENT_LOCAL':
            durability = DurabilityPolicy.TRANSIENT_LOCAL
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=reliability,
                      durability=durability)


def _topics_of(bag: Path, wanted: Optional[List[str]]) -> List[Tuple[str, str, list]]:
    reader = _open_reader(bag, _jazzy_typestore())
    try:
        seen = {}
        for conn in reader.connections:
            if wanted is None or conn.topic in wanted:
                seen.setdefault(conn.topic, (conn.topic, conn.msgtype, list(
                    getattr(conn.ext, 'offered_qos_profiles', []))))
        return list(seen.values())
    finally:
        reader.close()


def replay(node, bag: Path, rate: float, loop: bool, topics: Optional[List[str]],
           remaps: Dict[str, str], clock_hz: float, delay: float,
           wait_for_subscribers: float) -> int:
    """Publish the bag on ``node``; return the number of messages published."""
    wanted = ['/' + t.lstrip('/') for t in topics] if topics else None
    publishers = {}
    for topic, msgtype, offered in _topics_of(bag, wanted):
        try:
            cls = import_message_type(msgtype)
        except ValueError as exc:
            node.get_logger().warning(f'{topic}: {exc}; skipping it')
            continue
        publishers[topic] = node.create_publisher(cls, remaps.get(topic, topic),
                                                  _qos_profile(offered))
    if not publishers:
        raise BagError(f'{bag}: nothing to replay (topics: {wanted or "none in the bag"})')
    clock_pub = node.create_publisher(Clock, '/clock', 10) if clock_hz > 0 else None
    deadline = time.monotonic() + wait_for_subscribers
    while wait_for_subscribers > 0 and time.monotonic() < deadline and not all(
            p.get_subscription_count() > 0 for p in publishers.values()):
        rclpy.spin_once(node, timeout_sec=0.05)
    if delay > 0:
        time.sleep(delay)
    published = 0
    while True:
        wall_start: Optional[float] = None
        bag_start = 0
        next_clock = 0.0
        for topic, _, stamp, raw, _ in iter_raw_messages(bag, list(publishers)):
            if wall_start is None:
                wall_start, bag_start = time.monotonic(), stamp
            target = wall_start + (stamp - bag_start) * 1e-9 / rate
            while True:
                now = time.monotonic()
                if clock_pub is not None and now >= next_clock:
                    bag_now = bag_start + int(max(0.0, now - wall_start) * rate * 1e9)
                    clock_pub.publish(_clock(Clock, min(bag_now, stamp)))
                    next_clock = now + 1.0 / clock_hz
                remaining = target - now
                if remaining <= 0:
                    break
                if not rclpy.ok():  # Ctrl-C / SIGTERM during a long gap
                    return published
                wake = min(target, next_clock) if clock_pub is not None else target
                time.sleep(max(0.0, min(remaining, wake - now, 0.1)))
            if not rclpy.ok():
                return published
            try:
                if clock_pub is not None:
                    clock_pub.publish(_clock(Clock, stamp))
                publishers[topic].publish(bytes(raw))
            except RCLError:
                if not rclpy.ok():  # shut down between the check and the publish
                    return published
                raise
            published += 1
        if not loop or not rclpy.ok():
            return published


def _clock(cls, nanoseconds: int):
    msg = cls()
    msg.clock.sec, msg.clock.nanosec = divmod(int(nanoseconds), 10**9)
    return msg


def main(args: Optional[List[str]] = None) -> int:
    argv = sys.argv if args is None else args
    options = build_parser().parse_args(node_args('replay', argv))
    if options.rate <= 0:
        sys.stderr.write(f'replay: --rate must be > 0, got {options.rate}\n')
        return 2
    try:
        remaps = parse_remaps(options.remap)
    except ValueError as exc:
        sys.stderr.write(f'replay: {exc}\n')
        return 2

    def play(node) -> None:
        count = replay(node, Path(options.bag), options.rate, options.loop, options.topics,
                       remaps, options.clock, options.delay, options.wait_for_subscribers)
        if rclpy.ok():
            node.get_logger().info(f'replayed {count} messages from {options.bag}')

    return run_node('replay', lambda: rclpy.create_node('demo_replay'), argv, spin=play,
                    errors=(BagError,), error_status=1)


if __name__ == '__main__':
    sys.exit(main())
