"""A stand-in twist_mux (ros-teleop/twist_mux, Jazzy: 4.x), rebuilt from its C++ source.

    python twist_mux_standin.py --ros-args --params-file config/twist_mux.yaml \
        -r cmd_vel_out:=cmd_vel

What it keeps from upstream (``include/twist_mux/topic_handle.hpp``, ``src/twist_mux.cpp``):

* node ``twist_mux``; ``topics.<name>.{topic, timeout, priority}`` and
  ``locks.<name>.{topic, timeout, priority}`` from the parameters, priorities clamped to
  [0, 255]; ``use_stamped`` picks TwistStamped (true) or Twist for every input and the output;
* each velocity input subscribes with the system-default QoS (reliable, depth 10); its
  callback stores the receive time (the node clock, not the header stamp) and forwards the
  message to ``cmd_vel_out`` (reliable, keep last 1) only if it has the highest priority
  among the inputs that are not masked. An input is masked when its timeout (> 0) has expired
  or its priority is below the lock priority; a lock counts when it expired (timeout > 0)
  or its last std_msgs/Bool was true. Priorities compare strictly from 0, so an input of
  priority 0 never wins;
* it forwards ONLY from inside input callbacks: no timer ever sends anything, so an input
  that falls silent just stops being forwarded, and nothing is sent on exit;
* rclcpp's signal handling: SIGINT and SIGTERM shut the node down at once; SIGHUP has no
  handler and kills the process.

Every forwarded message is also written to stdout as a JSON line ``{"t", "input", "v", "w"}``.
"""
import json
import signal
import sys
import time
from typing import List

from demo_recorder.node_skeleton import run_node
from geometry_msgs.msg import Twist, TwistStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile
from std_msgs.msg import Bool


class Handle:
    """One input (velocity or lock): name, topic, timeout, priority and the last receive time."""

    def __init__(self, mux: 'TwistMux', name: str, topic: str, timeout: float,
                 priority: int) -> None:
        self.mux, self.name, self.topic = mux, name, topic
        self.timeout = timeout
        self.priority = max(0, min(255, priority))
        self.stamp = 0.0  # the message has expired before the first one arrives
        self.msg = None

    def has_expired(self) -> bool:
        return self.timeout > 0.0 and self.mux.now() - self.stamp > self.timeout


class VelocityHandle(Handle):
    def is_masked(self, lock_priority: int) -> bool:
        return self.has_expired() or self.priority < lock_priority

    def callback(self, msg) -> None:
        self.stamp = self.mux.now()
        self.msg = msg
        if self.mux.has_priority(self):
            self.mux.publish(self, msg)


class LockHandle(Handle):
    def is_locked(self) -> bool:
        return self.has_expired() or bool(self.msg is not None and self.msg.data)

    def callback(self, msg) -> None:
        self.stamp = self.mux.now()
        self.msg = msg


class TwistMux(Node):
    def __init__(self) -> None:
        super().__init__('twist_mux', allow_undeclared_parameters=True,
                         automatically_declare_parameters_from_overrides=True)
        stamped = self.get_parameter_or('use_stamped', None)
        self.stamped = bool(stamped.value) if stamped is not None and \
            stamped.value is not None else True
        self.msg_type = TwistStamped if self.stamped else Twist
        self.velocity: List[VelocityHandle] = self._handles('topics', VelocityHandle)
        self.locks: List[LockHandle] = self._handles('locks', LockHandle)
        self.cmd_pub = self.create_publisher(self.msg_type, 'cmd_vel_out', QoSProfile(depth=1))
        default_qos = QoSProfile(depth=10)  # rclcpp::SystemDefaultsQoS on Fast DDS
        for h in self.velocity:
            self.create_subscription(self.msg_type, h.topic, h.callback, default_qos)
        for h in self.locks:
            self.create_subscription(Bool, h.topic, h.callback, default_qos)

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _handles(self, prefix: str, kind) -> list:
        names = sorted({p.split('.')[1] for p in self._parameters if p.startswith(prefix + '.')
                        and p.count('.') == 2})
        handles = []
        for name in names:
            def value(key, default):
                param = self.get_parameter_or(f'{prefix}.{name}.{key}', None)
                return default if param is None or param.value is None else param.value
            handles.append(kind(self, name, value('topic', ''), float(value('timeout', 0.0)),
                                int(value('priority', 0))))
        return handles

    def lock_priority(self) -> int:
        priority = 0
        for lock in self.locks:
            if lock.is_locked() and priority < lock.priority:
                priority = lock.priority
        return priority

    def has_priority(self, handle: VelocityHandle) -> bool:
        lock_priority = self.lock_priority()
        priority, winner = 0, None
        for h in self.velocity:
            if not h.is_masked(lock_priority) and priority < h.priority:
                priority, winner = h.priority, h.name
        return handle.name == winner

    def publish(self, handle: VelocityHandle, msg) -> None:
        self.cmd_pub.publish(msg)
        twist = msg.twist if self.stamped else msg
        sys.stdout.write(json.dumps({'t': time.monotonic(), 'input': handle.name,
                                     'v': twist.linear.x, 'w': twist.angular.z}) + '\n')
        sys.stdout.flush()


def main() -> int:
    signal.signal(signal.SIGHUP, signal.SIG_DFL)  # rclcpp installs none: the process dies
    # rclpy's handlers: SIGINT and SIGTERM shut down at once.
    return run_node('twist_mux', TwistMux, sys.argv)


if __name__ == '__main__':
    sys.exit(main())
