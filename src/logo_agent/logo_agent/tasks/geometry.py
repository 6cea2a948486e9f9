"""Planar geometry of the TurtleBot tasks (pure numpy, no ROS).

Angles follow REP-103: radians, counter-clockwise positive, yaw 0 along +x.
"""
import math
from typing import Tuple

import numpy as np


def wrap_angle(angle):
    """Wrap an angle (scalar or array) into [-pi, pi).

    Uses the modulo form, so inputs many turns away wrap exactly, and pi maps to -pi.
    """
    return np.mod(np.asarray(angle, dtype=np.float64) + math.pi, 2.0 * math.pi) - math.pi


def heading_to(x: float, y: float, x_w: float, y_w: float) -> float:
    """Return theta_w, the heading [rad] of the ray from the robot (x, y) to the waypoint."""
    return math.atan2(y_w - y, x_w - x)


def track_error(dx: float, dy: float, heading_error: float) -> float:
    """Return the paper's d_t: squared distance times sin^2 of the heading error, plus L1 distance.

    d_t = (dx^2 + dy^2) sin^2(theta_w - theta) + |dx| + |dy|, with dx = x - x_w, dy = y - y_w.
    The first term grows with the cross-track error, the second with the along-track one.
    """
    return (dx * dx + dy * dy) * math.sin(heading_error) ** 2 + abs(dx) + abs(dy)


def sector_minima(scan: np.ndarray, num_sectors: int, range_max: float,
                  first_sector_center_deg: float = 0.0) -> np.ndarray:
    """Return the minimum range in each of ``num_sectors`` equal angular sectors of a scan.

    ``scan`` holds one range per beam, beam i at i * 360 / len(scan) degrees CCW from the
    lidar's +x axis (the LDS-01 layout). Sector k spans the half-open angle interval
    [c_k - w/2, c_k + w/2) with w = 360 / num_sectors and c_k = first_sector_center_deg + k w,
    so with the default centre 0 sector 0 looks straight ahead and the sectors go CCW.
    Ranges beyond ``range_max`` (REP-117 +inf included) read as ``range_max``; NaN beams are
    ignored, and a sector with no valid beam reads NaN (the caller treats that as invalid data).
    """
    ranges = np.asarray(scan, dtype=np.float64)
    if ranges.ndim != 1 or ranges.size == 0 or ranges.size % num_sectors:
        raise ValueError(
            f'scan: expected a 1-D array whose length is a multiple of {num_sectors}, '
            f'got shape {ranges.shape}')
    beams = ranges.size
    per_sector = beams // num_sectors
    # Rotate so that the first beam of sector 0 sits at index 0.
    start = int(round((first_sector_center_deg - 180.0 / num_sectors) * beams / 360.0))
    rotated = np.roll(ranges, -start).reshape(num_sectors, per_sector)
    clipped = np.where(np.isnan(rotated), np.nan, np.minimum(rotated, range_max))
    out = np.full(num_sectors, np.nan)
    valid = ~np.isnan(clipped)
    has_valid = valid.any(axis=1)
    out[has_valid] = np.min(np.where(valid, clipped, np.inf), axis=1)[has_valid]
    return out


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
