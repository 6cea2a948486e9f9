"""Odometry integrated from the wheel joints, as Gazebo's diff-drive system computes it.

Jazzy's turtlebot3_gazebo drives the Burger with gz-sim's DiffDrive system, whose odometry
(gz::math::DiffDriveOdometry) never sees the true pose: each update it turns the change of
the two wheel joint angles into travelled arcs (radius x angle), the mean as the distance
and their difference over the wheel separation as the turn, and integrates them:

- |turn| below 1e-6 rad: second-order Runge-Kutta (advance along the mid-step heading);
- otherwise the exact arc (a circle of radius distance / turn).

So its odom drifts from the true pose whenever the wheels slip, as a real robot's does. The
velocities are the distance and the turn over the time since the previous update. Pure
numpy-free maths; the sim node feeds it the simulated wheel angles.
"""
import math
from typing import Sequence, Tuple


class WheelOdometry:
    """Dead reckoning from the left and right wheel angles [rad] (see the module docstring).

    Args:
        wheel_radius: [m] (Burger: 0.033).
        wheel_separation: [m] between the wheels (Burger: 0.160).
    """

    def __init__(self, wheel_radius: float, wheel_separation: float) -> None:
        if not (wheel_radius > 0 and wheel_separation > 0):
            raise ValueError('wheel_radius and wheel_separation must be > 0, got %r, %r'
                             % (wheel_radius, wheel_separation))
        self.wheel_radius = float(wheel_radius)
        self.wheel_separation = float(wheel_separation)
        self.pose = (0.0, 0.0, 0.0)
        self.twist = (0.0, 0.0)
        self._wheels = (0.0, 0.0)

    def reset(self, pose: Sequence[float], wheels: Sequence[float]) -> None:
        """Start again from ``pose`` (x, y, yaw) with the wheels at ``wheels`` (left, right)."""
        self.pose = tuple(float(v) for v in pose[:3])
        self.twist = (0.0, 0.0)
        self._wheels = (float(wheels[0]), float(wheels[1]))

    def update(self, wheels: Sequence[float], dt: float) -> Tuple[float, float, float]:
        """Integrate the wheels' motion since the last call over ``dt`` s; return the pose."""
        left, right = float(wheels[0]), float(wheels[1])
        d_left = (left - self._wheels[0]) * self.wheel_radius
        d_right = (right - self._wheels[1]) * self.wheel_radius
        self._wheels = (left, right)
        distance = 0.5 * (d_left + d_right)
        turn = (d_right - d_left) / self.wheel_separation
        x, y, yaw = self.pose
        if abs(turn) < 1e-6:
            heading = yaw + 0.5 * turn
            x += distance * math.cos(heading)
            y += distance * math.sin(heading)
        else:
            radius = distance / turn
            x += radius * (math.sin(yaw + turn) - math.sin(yaw))
            y -= radius * (math.cos(yaw + turn) - math.cos(yaw))
        yaw = math.atan2(math.sin(yaw + turn), math.cos(yaw + turn))
        self.pose = (x, y, yaw)
        self.twist = (distance / dt, turn / dt) if dt > 0 else (0.0, 0.0)
        return self.pose
