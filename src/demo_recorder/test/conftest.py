"""Shared helpers of demo_recorder's tests: known messages, bag builders, comparisons."""
import importlib.util
import math
from pathlib import Path
import sys
from typing import Dict, List, Sequence, Tuple

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
KNOWN_SCRIPT = HERE / 'known_messages.py'

_spec = importlib.util.spec_from_file_location('demo_known_messages', KNOWN_SCRIPT)
known = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(known)

TYPES = {
    'Odometry': 'nav_msgs/msg/Odometry',
    'LaserScan': 'sensor_msgs/msg/LaserScan',
    'Twist': 'geometry_msgs/msg/Twist',
    'TwistStamped': 'geometry_msgs/msg/TwistStamped',
    'PoseStamped': 'geometry_msgs/msg/PoseStamped',
}
# A 15-row (v, omega) table within the Burger's limits, like a task config's.
ACTION_TABLE = np.array([(v, w) for v in (0.0, 0.11, 0.22) for w in (-2.0, -1.0, 0.0, 1.0, 2.0)])


def msgtype_of(msg) -> str:
    return TYPES[type(msg).__name__]


def write_bag(path: Path, events: Sequence[Tuple[float, str, object]], storage: str = 'mcap',
              version: int = 9) -> Path:
    """Write a bag of rclpy messages [(time_s, topic, msg)] via demo_recorder's BagWriter."""
    from rclpy.serialization import serialize_message

    from demo_recorder.bagio import BagWriter, make_qos
    writer = BagWriter(path, storage=storage, version=version)
    for t, topic, msg in events:
        if not writer.has_topic(topic):
            writer.add_topic(topic, msgtype_of(msg), [make_qos()])
        writer.write(topic, int(round(t * 1e9)), serialize_message(msg))
    writer.close()
    return path


def raw_messages(path) -> Dict[str, List[Tuple[int, bytes, str]]]:
    from demo_recorder.bagio import iter_raw_messages
    result: Dict[str, List[Tuple[int, bytes, str]]] = {}
    for topic, msgtype, stamp, raw, _ in iter_raw_messages(path):
        result.setdefault(topic, []).append((stamp, bytes(raw), msgtype))
    return result


def decoded_messages(path) -> Dict[str, list]:
    """{topic without '/': [rclpy messages]} deserialised from the bag's raw CDR."""
    from rclpy.serialization import deserialize_message

    from demo_recorder.record_node import import_message_type
    return {topic.lstrip('/'): [deserialize_message(raw, import_message_type(t))
                                for _, raw, t in items]
            for topic, items in raw_messages(path).items()}


def assert_fields_equal(actual, expected, where: str = 'msg') -> None:
    """Compare two ROS messages field by field (recursively), naming the first difference."""
    if hasattr(expected, 'get_fields_and_field_types'):
        assert type(actual) is type(expected), f'{where}: {type(actual)} != {type(expected)}'
        for field in expected.get_fields_and_field_types():
            assert_fields_equal(getattr(actual, field), getattr(expected, field),
                                f'{where}.{field}')
        return
    if isinstance(expected, (list, tuple)) or hasattr(expected, 'typecode') or isinstance(
            expected, np.ndarray):
        assert len(actual) == len(expected), f'{where}: length {len(actual)} != {len(expected)}'
        for i, (a, e) in enumerate(zip(actual, expected)):
            assert_fields_equal(a, e, f'{where}[{i}]')
        return
    if isinstance(expected, float) and math.isnan(expected):
        assert math.isnan(actual), f'{where}: {actual} != nan'
        return
    assert actual == expected, f'{where}: {actual!r} != {expected!r}'


def waypoint_observation(sample):
    """Test task: (x - x_g, y - y_g, wrapped yaw error to the goal); None without a goal."""
    if sample.goal is None:
        return None
    dx, dy = sample.pose[0] - sample.goal[0], sample.pose[1] - sample.goal[1]
    heading = math.atan2(-dy, -dx)
    error = math.atan2(math.sin(heading - sample.pose[2]), math.cos(heading - sample.pose[2]))
    return np.array([dx, dy, error])


def run_cli(module: str, *args: str, timeout: float = 60.0):
    import subprocess
    return subprocess.run([sys.executable, '-m', module, *args], capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture
def helpers():
    """Give this module: bag builders, comparisons and the known messages (``helpers.known``)."""
    return sys.modules[__name__]
