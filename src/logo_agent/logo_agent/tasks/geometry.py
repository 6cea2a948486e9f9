"""Planar geometry of the TurtleBot tasks (pure numpy, no ROS).

Angles follow REP-103: radians, counter-clockwise positive, yaw 0 along +x.
"""
import dataclasses
import functools
import math
from typing import Any, Optional, Tuple

import numpy as np


def wrap_angle(angle):
    """Wrap an angle (scalar or array) into [-pi, pi).

    Uses the modulo form, so inputs many turns away wrap exactly, and pi maps to -pi. A Python
    float takes Python's ``%``, which is numpy's ``mod`` bit for bit (both are C's ``fmod``
    moved to the divisor's sign), without an array round trip: the envs wrap a few scalars
    on every step.
    """
    if type(angle) is float:
        return np.float64((angle + math.pi) % _TWO_PI - math.pi)
    return np.mod(np.asarray(angle, dtype=np.float64) + math.pi, _TWO_PI) - math.pi


_TWO_PI = 2.0 * math.pi


def heading_to(x: float, y: float, x_w: float, y_w: float) -> float:
    """Return theta_w, the heading [rad] of the ray from the robot (x, y) to the waypoint."""
    return math.atan2(y_w - y, x_w - x)


def track_error(dx: float, dy: float, heading_error: float) -> float:
    """Return the paper's d_t: squared distance times sin^2 of the heading error, plus L1 distance.

    d_t = (dx^2 + dy^2) sin^2(theta_w - theta) + |dx| + |dy|, with dx = x - x_w, dy = y - y_w.
    The first term grows with the cross-track error, the second with the along-track one.
    """
    return (dx * dx + dy * dy) * math.sin(heading_error) ** 2 + abs(dx) + abs(dy)


#: A scan is usable when each lidar sector holds at least this many beams by angle. Both
#: TurtleBot3 lidars give about 60 per 60-degree sector (LDS-01: 360 beams; LDS-02: 330-345,
#: varying from scan to scan); fewer than 10 (a beam every 6 degrees) is a truncated or
#: narrow-field scan that cannot vouch for the whole sector. Beams count whatever they read:
#: in open space almost every beam is a 'no return' (0.0 from LDS-01, NaN from LDS-02), and
#: that is information, not a fault.
MIN_BEAMS_PER_SECTOR = 10


class ScanError(ValueError):
    """A scan cannot be read as a whole (bad geometry, or a sector without enough beams)."""


@dataclasses.dataclass(frozen=True, eq=False)
class Scan:
    """One lidar sweep and the sensor_msgs/LaserScan geometry needed to read it.

    Beam i points at ``angle_min + i * angle_increment`` [rad] in the lidar frame (wrapped;
    a negative increment is a lidar spinning clockwise). ``angle_increment`` None means the
    ideal full circle 2 pi / len(ranges), the layout of the in-process simulators (angle_min
    0). Readings (REP-117 and the TurtleBot3 drivers): a finite value in [max(range_min, 0+),
    range_max] is a return; 0.0 (LDS-01's 'no return'), NaN (LDS-02's empty bin), +inf,
    values below range_min or above range_max, and negative values mean nothing within range;
    -inf (REP-117 'too close') is an obstacle at the sensor.
    """

    ranges: np.ndarray
    angle_min: float = 0.0
    angle_increment: Optional[float] = None
    range_min: float = 0.0
    range_max: float = math.inf

    @classmethod
    def from_laser_scan(cls, msg: Any) -> 'Scan':
        """Build from anything shaped like sensor_msgs/LaserScan (rclpy or rosbags)."""
        ranges = msg.ranges
        try:  # rclpy gives array.array('f'): view it without a per-element copy
            values = np.frombuffer(ranges, dtype=np.float32).astype(np.float64)
        except (TypeError, ValueError):
            values = np.asarray(ranges, dtype=np.float64)
        return cls(values, float(msg.angle_min), float(msg.angle_increment),
                   float(msg.range_min), float(msg.range_max))

    @property
    def increment(self) -> float:
        """The angle between consecutive beams [rad]."""
        if self.angle_increment is None:
            return 2.0 * math.pi / max(len(self.ranges), 1)
        return float(self.angle_increment)

    def angles(self) -> np.ndarray:
        """Beam angles [rad], wrapped into [-pi, pi)."""
        return wrap_angle(self.angle_min + np.arange(len(self.ranges)) * self.increment)

    def returns(self) -> np.ndarray:
        """Mask of beams that saw something: a return in range, or -inf (too close)."""
        r = np.asarray(self.ranges, dtype=np.float64)
        return self._in_range(r) | (r == -np.inf)

    def _in_range(self, r: np.ndarray) -> np.ndarray:
        """Mask of finite readings in [max(range_min, 0+), range_max] (NaN compares False)."""
        hit = r >= self.range_min if self.range_min > 0.0 else r > 0.0
        hit &= r <= self.range_max
        if not math.isfinite(self.range_max):
            hit &= np.isfinite(r)
        return hit

    def distances(self, max_range: float) -> np.ndarray:
        """Return per-beam distances [m].

        Returns are clipped to ``max_range``, nothing in range reads ``max_range``, too
        close (-inf) reads 0.
        """
        r = np.asarray(self.ranges, dtype=np.float64)
        out = np.where(self._in_range(r), np.minimum(r, max_range), max_range)
        out[r == -np.inf] = 0.0
        return out


def as_scan(scan: Any) -> Scan:
    """Return ``scan`` as a :class:`Scan`; a bare array gets the ideal full-circle layout."""
    if isinstance(scan, Scan):
        return scan
    return Scan(np.asarray(scan, dtype=np.float64))


def _check_geometry(scan: Scan) -> None:
    ranges = np.asarray(scan.ranges)
    if ranges.ndim != 1 or ranges.size == 0:
        raise ScanError(f'scan: expected a 1-D array of ranges, got shape {ranges.shape}')
    if not (math.isfinite(scan.angle_min) and math.isfinite(scan.increment)
            and scan.increment != 0.0):
        raise ScanError(f'scan: angle_min {scan.angle_min!r} and angle_increment '
                        f'{scan.increment!r} must be finite, the increment non-zero')


def sector_minima(scan: Any, num_sectors: int, range_max: float,
                  first_sector_center_deg: float = 0.0) -> np.ndarray:
    """Return the nearest distance seen in each of ``num_sectors`` equal angular sectors.

    ``scan`` is a :class:`Scan` or a bare array of ranges (beam i at i * 360 / len degrees,
    the in-process simulators' layout). Beams are binned by their angle, never by index, so
    any beam count, any angle_min and either spin direction read alike. Sector k spans the
    half-open interval [c_k - w/2, c_k + w/2) with w = 360 / num_sectors and
    c_k = first_sector_center_deg + k w, CCW from the lidar's +x: with the default centre 0,
    sector 0 looks straight ahead. Each beam reads as :meth:`Scan.distances` (nothing in
    range = ``range_max``, returns clipped to it), so a sector that saw nothing reads
    ``range_max``.

    Raises ScanError when the scan is unusable as a whole: bad geometry, or a sector with
    fewer than :data:`MIN_BEAMS_PER_SECTOR` beams.
    """
    data = as_scan(scan)
    _check_geometry(data)
    order, starts = _sector_layout(len(data.ranges), float(data.angle_min), data.increment,
                                   num_sectors, float(first_sector_center_deg))
    distances = data.distances(range_max)
    return np.minimum(np.minimum.reduceat(distances[order], starts), float(range_max))


@functools.lru_cache(maxsize=64)
def _sector_layout(beams: int, angle_min: float, increment: float, num_sectors: int,
                   first_sector_center_deg: float) -> Tuple[np.ndarray, np.ndarray]:
    """(beam order by sector, first position of each sector in it) for one scan geometry.

    A lidar keeps its geometry from scan to scan (LDS-02 varies its beam count a little), so
    the binning is worked out once per geometry. Raises ScanError for a sector with fewer
    than MIN_BEAMS_PER_SECTOR beams (each time: errors are not cached).
    """
    angles = wrap_angle(angle_min + np.arange(beams) * increment)
    width = 2.0 * math.pi / num_sectors
    offset = math.radians(first_sector_center_deg) - width / 2.0
    position = np.mod(angles - offset, 2.0 * math.pi) / width
    # A beam on a boundary belongs to the sector it opens (half-open intervals); the
    # tolerance absorbs the rounding of i * increment.
    sector = np.floor(position + 1e-9).astype(np.int64) % num_sectors
    counts = np.bincount(sector, minlength=num_sectors)
    if counts.min() < MIN_BEAMS_PER_SECTOR:
        k = int(np.argmin(counts))
        centre = first_sector_center_deg + k * 360.0 / num_sectors
        raise ScanError(
            f'scan unusable: sector {k} (centred {centre:g} deg) holds {counts[k]} beam(s), '
            f'fewer than {MIN_BEAMS_PER_SECTOR} ({beams} beams, angle_min {angle_min:.4f}, '
            f'angle_increment {increment:.5f} rad)')
    order = np.argsort(sector, kind='stable')
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    order.setflags(write=False)
    starts.setflags(write=False)
    return order, starts


def nearest_ahead(scan: Any, half_angle: float) -> float:
    """Nearest return [m] within +-``half_angle`` [rad] of the lidar's +x (inf if none).

    Only beams that saw something count (:meth:`Scan.returns`; -inf reads 0).
    """
    data = as_scan(scan)
    _check_geometry(data)
    ahead = (np.abs(data.angles()) <= half_angle) & data.returns()
    if not ahead.any():
        return math.inf
    return float(np.min(data.distances(math.inf)[ahead]))


def waypoint_in_start_frame(start_pose: Tuple[float, float, float], offset: Tuple[float, float],
                            nominal_yaw: float) -> Tuple[float, float]:
    """Place a waypoint given in the task's nominal start frame relative to the actual start pose.

    The task draws waypoints as if the robot started at the origin with yaw ``nominal_yaw``
    (pi/2: heading +y). A robot that resets elsewhere gets the same waypoint relative to itself.
    """
    x0, y0, yaw0 = start_pose
    rot = yaw0 - nominal_yaw
    c, s = math.cos(rot), math.sin(rot)
    return (x0 + c * offset[0] - s * offset[1], y0 + s * offset[0] + c * offset[1])
