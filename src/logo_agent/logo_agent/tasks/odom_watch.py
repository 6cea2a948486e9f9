"""Continuity of odometry: notice a jump or a gap, hold still until odom is continuous again.

An odometry reset (``ros2 service call /reset`` on turtlebot3_node 2.3.6 and later, or a
restarted bringup) moves the odom frame under a running policy: the pose jumps back to
(0, 0, 0), usually after a pause in which no odom arrives (turtlebot3_node sleeps 5 s
recalibrating the gyro). Waypoints are odom-frame positions, so driving on across the jump
would take the robot somewhere else. :class:`OdomWatch` reads the odom stream by the times
the messages arrive (a steady clock: header stamps may be wrong or from another clock):

- a **gap**: two consecutive messages arriving more than ``gap`` seconds apart;
- a **jump**: a step between consecutive messages longer than the robot can drive in the
  time between them (``max_linear * dt + jump_distance``), or a turn larger than
  ``max_angular * dt + jump_angle``.

Either starts a hold that lasts until ``settle`` seconds of continuous odom have followed
it (and at least one message after it); a new gap or jump during the hold starts it again.
No rclpy here: the policy node feeds it and stops the robot while :meth:`OdomWatch.holding`
returns a reason.
"""
from dataclasses import dataclass
import math
from typing import Optional, Tuple


@dataclass(frozen=True)
class OdomWatchConfig:
    """Thresholds of :class:`OdomWatch` (the policy node's ``odom_*`` parameters)."""

    #: Fastest the robot can drive [m/s] and turn [rad/s]: what odom can change by per second.
    max_linear: float = 0.22
    max_angular: float = 2.84
    #: Slack [m] and [rad] on top of that before a step counts as a jump (odom noise, slip).
    jump_distance: float = 0.1
    jump_angle: float = 0.5
    #: Seconds between the arrivals of consecutive odom messages that count as a gap.
    gap: float = 0.5
    #: Seconds of continuous odom after a jump or gap before driving again.
    settle: float = 0.5

    def __post_init__(self) -> None:
        for key in ('max_linear', 'max_angular', 'jump_distance', 'jump_angle', 'gap'):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'{key}: expected a positive number, got {value!r}')
        if not (math.isfinite(self.settle) and self.settle >= 0):
            raise ValueError(f'settle: expected seconds >= 0, got {self.settle!r}')


def _angle_step(a: float, b: float) -> float:
    """Return |b - a| wrapped to [0, pi]."""
    return abs(math.atan2(math.sin(b - a), math.cos(b - a)))


class OdomWatch:
    """Follows consecutive odom poses; see the module docstring."""

    def __init__(self, config: OdomWatchConfig = OdomWatchConfig()) -> None:
        self.config = config
        self._last: Optional[Tuple[float, float, float, float]] = None  # x, y, yaw, time
        self._confirmed = True  # a message came after the last jump or gap
        self._hold_reason = ''
        self._hold_until = -math.inf
        self.last_event = ''  # one line on the most recent jump or gap

    def update(self, pose: Tuple[float, float, float], stamp: float) -> Optional[str]:
        """Take one odom message (pose, arrival time in s); return a line when a hold begins.

        A time that does not advance (a clock that stood still) is ignored.
        """
        x, y, yaw = pose
        last, self._last = self._last, None
        if last is not None and stamp <= last[3]:
            self._last = last
            return None
        self._last = (x, y, yaw, stamp)
        if last is None:
            return None
        cfg = self.config
        dt = stamp - last[3]
        event = None
        if dt > cfg.gap:
            event = ('odom gap', f'no odom for {dt:.2f} s')
        else:
            step = math.hypot(x - last[0], y - last[1])
            turn = _angle_step(last[2], yaw)
            if step > cfg.max_linear * dt + cfg.jump_distance:
                event = ('odom jump', f'odom jumped {step:.2f} m in {dt:.3f} s')
            elif turn > cfg.max_angular * dt + cfg.jump_angle:
                event = ('odom jump', f'odom turned {math.degrees(turn):.0f} deg in '
                                      f'{dt:.3f} s')
        if event is None:
            self._confirmed = True
            return None
        started = not self.holding(stamp)
        self._confirmed = False
        self._hold_reason = event[0]
        self._hold_until = stamp + cfg.settle
        self.last_event = event[1]
        return event[1] if started else None

    def holding(self, now: Optional[float] = None) -> str:
        """Return 'odom jump' or 'odom gap' while a hold lasts, else ''.

        ``now``: the time to judge at, on the clock of :meth:`update` (default: the last
        message's arrival).
        """
        if self._last is None:
            return ''
        now = self._last[3] if now is None else now
        held = now < self._hold_until or not self._confirmed
        return self._hold_reason if held else ''
