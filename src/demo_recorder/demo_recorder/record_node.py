"""``ros2 run demo_recorder record``: record demonstrations into a rosbag2 (MCAP or sqlite3).

Subscribes the configured topics as raw CDR (no deserialisation), with QoS adapted
to the publishers it finds, and writes them through rosbags' Writer (metadata
version 9) with each publisher's offered QoS profiles in the metadata. Types come
from the ROS graph, or from ``topic_types`` for topics not yet published.

Start/stop: recording starts at once, or on the ``~/start`` service
(std_srvs/Trigger) with ``start_paused``; ``~/stop`` finalises the current bag
(a later ``~/start`` opens the next one, ``<output>_1``, ...); ``duration`` > 0
stops and exits after that many seconds. Ctrl-C and SIGTERM finalise the bag.
Every ``flush_period`` seconds the data is made durable, so after SIGKILL at most
that much is lost and ``ros2 run demo_recorder inspect --repair BAG`` rebuilds a
complete bag (metadata.yaml is only written on a clean stop).
"""
import argparse
import dataclasses
import importlib
from pathlib import Path
import sys
import time
from typing import Dict, List, Optional, Tuple

from demo_recorder.bagio import BagWriter, default_bag_path, qos_from_profile
from demo_recorder.node_skeleton import (
    dataclass_parameters, declare_parameters, node_args, run_node,
)
from demo_recorder.reader import BagError
import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger


DEFAULT_TOPICS = ('odom', 'scan', 'cmd_vel', 'goal_pose')


@dataclasses.dataclass(frozen=True)
class RecorderConfig:
    """Parameters of the ``demo_recorder`` node (config/recorder.yaml)."""

    #: Bag directory to create; '' = demos/demo_<UTC time>.
    output: str = ''
    #: Storage plugin: 'mcap' (Jazzy's default) or 'sqlite3'.
    storage: str = 'mcap'
    #: Topics to record; relative names resolve in the node's namespace.
    topics: Tuple[str, ...] = DEFAULT_TOPICS
    #: Optional 'topic=pkg/msg/Type' entries for topics not discovered from the graph.
    topic_types: Tuple[str, ...] = ()
    #: Stop and exit after this many seconds of recording; 0 = until stopped.
    duration: float = 0.0
    #: Wait for the ~/start service before recording.
    start_paused: bool = False
    #: Seconds between making the data durable (bounds the loss after SIGKILL).
    flush_period: float = 1.0
    #: Seconds between looks at the ROS graph for the topics' publishers.
    discovery_period: float = 0.2
    #: Exit the node when ~/stop is called (duration-limited runs always exit).
    exit_on_stop: bool = False

    def __post_init__(self) -> None:
        if self.storage not in ('mcap', 'sqlite3'):
            raise ValueError(f"storage: expected 'mcap' or 'sqlite3', got {self.storage!r}")
        if not self.topics or any(not isinstance(t, str) or not t.strip('/')
                                  for t in self.topics):
            raise ValueError(f'topics: expected a non-empty list of names, got '
                             f'{list(self.topics)!r}')
        for entry in self.topic_types:
            if '=' not in entry or entry.count('/') < 2:
                raise ValueError(f"topic_types: expected 'topic=pkg/msg/Type', got {entry!r}")
        if self.duration < 0:
            raise ValueError(f'duration: expected >= 0 seconds, got {self.duration}')
        if self.flush_period <= 0:
            raise ValueError(f'flush_period: expected > 0 seconds, got {self.flush_period}')
        if self.discovery_period <= 0:
            raise ValueError(f'discovery_period: expected > 0, got {self.discovery_period}')

    def type_map(self) -> Dict[str, str]:
        return dict(entry.split('=', 1) for entry in self.topic_types)


#: The node's parameters and their defaults: RecorderConfig's fields.
PARAMETERS = dataclass_parameters(RecorderConfig)


def import_message_type(name: str):
    """Import the Python class of ``pkg/msg/Type`` (ValueError naming it when absent)."""
    parts = name.split('/')
    if len(parts) != 3:
        raise ValueError(f'message type {name!r}: expected pkg/msg/Type')
    try:
        return getattr(importlib.import_module(f'{parts[0]}.{parts[1]}'), parts[2])
    except (ImportError, AttributeError):
        raise ValueError(f'message type {name!r} is not installed') from None


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='ros2 run demo_recorder record',
        description='Record odom, scan, cmd_vel and goal_pose (or --topics) into a rosbag2 '
                    '(MCAP or sqlite3). Ctrl-C/SIGTERM finalise the bag. Node parameters '
                    '(config/recorder.yaml) can also be given with --ros-args --params-file.')
    parser.add_argument('-o', '--output', help='bag directory to create '
                        '(default: demos/demo_<UTC time>)')
    parser.add_argument('-s', '--storage', choices=('mcap', 'sqlite3'),
                        help='storage plugin (default mcap)')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC',
                        help='topics to record (default: odom scan cmd_vel goal_pose)')
    parser.add_argument('--type', action='append', dest='topic_types', metavar='TOPIC=TYPE',
                        help='type of a topic, e.g. cmd_vel=geometry_msgs/msg/TwistStamped '
                             '(default: discovered from the graph)')
    parser.add_argument('-d', '--duration', type=float,
                        help='seconds to record, then exit (default 0: until stopped)')
    parser.add_argument('--paused', action='store_true', default=None,
                        help='wait for the ~/start service before recording')
    parser.add_argument('--flush-period', type=float, help='seconds between flushes (1.0)')
    return parser


class RecorderNode(Node):
    """Raw-CDR recorder: subscriptions in, one BagWriter per recording segment."""

    def __init__(self, overrides: Dict[str, object]) -> None:
        super().__init__('demo_recorder')
        values = declare_parameters(self, PARAMETERS)
        values.update({k: v for k, v in overrides.items() if v is not None})
        values['topics'] = tuple(values['topics'])
        values['topic_types'] = tuple(t for t in values['topic_types'] if t)
        self.config = RecorderConfig(**values)
        self.finished = False
        self._segment = 0
        self._writer: Optional[BagWriter] = None
        self._started_at: Optional[float] = None
        self._subs: Dict[str, Tuple[object, str]] = {}
        self._given = {self.resolve_topic_name(k): v
                       for k, v in self.config.type_map().items()}
        self._wanted = [self.resolve_topic_name(t) for t in self.config.topics]
        self.bags: List[str] = []
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._failed: set = set()
        self.create_service(Trigger, '~/start', self._on_start)
        self.create_service(Trigger, '~/stop', self._on_stop)
        self._discover()
        self.create_timer(self.config.discovery_period, self._discover)
        self.create_timer(self.config.flush_period, self._flush)
        self.create_timer(0.05, self._check_duration)
        if not self.config.start_paused:
            self.start()

    # ---------------------------------------------------------------- segments
    def _next_path(self) -> Path:
        base = Path(self.config.output) if self.config.output else default_bag_path()
        path = base if self._segment == 0 else base.with_name(
            f'{base.name}_{self._segment}')
        self._segment += 1
        return path

    def start(self) -> str:
        if self._writer is None:
            path = self._next_path()
            self._writer = BagWriter(path, storage=self.config.storage, custom_data={
                'demo_recorder.topics': ','.join(self._wanted)})
            self._started_at = time.monotonic()
            self.bags.append(str(path))
            self.get_logger().info(f'recording {", ".join(self._wanted)} into {path} '
                                   f'({self.config.storage})')
        return str(self._writer.path)

    def stop(self) -> Optional[str]:
        writer, self._writer = self._writer, None
        if writer is None:
            return None
        writer.close()
        counts = ', '.join(f'{t}: {n}' for t, n in sorted(writer.topics.items()))
        self.get_logger().info(f'finalised {writer.path} ({counts or "no messages"})')
        return str(writer.path)

    def _on_start(self, request, response):
        response.message = self.start()
        response.success = True
        return response

    def _on_stop(self, request, response):
        path = self.stop()
        response.success = path is not None
        response.message = path or 'not recording'
        if self.config.exit_on_stop:
            self.finished = True
        return response

    def _check_duration(self) -> None:
        if (self.config.duration > 0 and self._started_at is not None
                and self._writer is not None
                and time.monotonic() - self._started_at >= self.config.duration):
            self.stop()
            self.finished = True

    def _flush(self) -> None:
        if self._writer is not None:
            self._writer.flush()

    # --------------------------------------------------------------- discovery
    def _discover(self) -> None:
        graph = dict(self.get_topic_names_and_types())
        for topic in self._wanted:
            if topic in self._subs:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            msgtype = self._given.get(topic)
            known = graph.get(topic, [])
            if msgtype is not None and known and msgtype not in known:
                self.get_logger().warning(
                    f'{topic} is published as {", ".join(known)}, not {msgtype} as '
                    f'configured; its messages will not match')
            if msgtype is None:
                types = graph.get(topic, [])
                if not types or not publishers:
                    continue
                if len(types) > 1:
                    self.get_logger().warning(f'{topic} has types {types}; recording '
                                              f'{types[0]}')
                msgtype = types[0]
            self._subscribe(topic, msgtype, [p.qos_profile for p in publishers])

    def _subscribe(self, topic: str, msgtype: str, offered: list) -> None:
        try:
            cls = import_message_type(msgtype)
        except ValueError as exc:
            self.get_logger().error(f'{topic}: {exc}; not recording it')
            self._subs[topic] = (None, msgtype)
            return
        reliable = bool(offered) and all(
            p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
        latched = bool(offered) and all(
            p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=1000,
            reliability=(ReliabilityPolicy.RELIABLE if reliable
                         else ReliabilityPolicy.BEST_EFFORT),
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                        else DurabilityPolicy.VOLATILE))
        sub = self.create_subscription(
            cls, topic,
            lambda data, info, t=topic, m=msgtype: self._on_message(t, m, data, info),
            qos, raw=True)
        self._subs[topic] = (sub, msgtype)
        self.get_logger().info(f'subscribed {topic} [{msgtype}] '
                               f'({"reliable" if reliable else "best effort"}'
                               f'{", transient local" if latched else ""})')

    def _on_message(self, topic: str, msgtype: str, data: bytes, info) -> None:
        writer = self._writer
        if writer is None:
            return
        # The middleware's arrival time keeps the order messages really arrived in,
        # whatever order the executor runs the callbacks in; with sim time (or no
        # arrival stamp) the node clock at the callback is used instead.
        stamp = 0
        if not self._sim_time:
            stamp = int(info.get('received_timestamp', 0)) if isinstance(info, dict) else 0
        if stamp <= 0:
            stamp = self.get_clock().now().nanoseconds
        if not writer.has_topic(topic):
            if topic in self._failed:
                return
            offered = [qos_from_profile(p.qos_profile)
                       for p in self.get_publishers_info_by_topic(topic)]
            try:
                writer.add_topic(topic, msgtype, offered)
            except BagError as exc:
                self._failed.add(topic)
                self.get_logger().error(f'not recording {topic}: {exc}')
                return
            self.get_logger().info(f'receiving {topic} [{msgtype}]')
        writer.write(topic, stamp, data)

    def spin_until_finished(self) -> None:
        """Record until stopped, or until ``duration`` or ``~/stop`` (exit_on_stop) end it."""
        while rclpy.ok() and not self.finished:
            rclpy.spin_once(self, timeout_sec=0.1)

    def destroy_node(self) -> None:
        self.stop()
        super().destroy_node()


def main(args: Optional[List[str]] = None) -> int:
    argv = sys.argv if args is None else args
    options = build_parser().parse_args(node_args('record', argv))
    overrides = {'output': options.output, 'storage': options.storage,
                 'topics': options.topics, 'topic_types': options.topic_types,
                 'duration': options.duration, 'start_paused': options.paused,
                 'flush_period': options.flush_period}
    # Ctrl-C and SIGTERM finalise the bag (RecorderNode.stop), which no signal may cut short.
    return run_node('record', lambda: RecorderNode(overrides), argv,
                    spin=RecorderNode.spin_until_finished, on_exit=RecorderNode.stop,
                    errors=(ValueError, BagError))


if __name__ == '__main__':
    sys.exit(main())
