"""What the TurtleBot3 lidar drivers publish, made from an ideal scan (pure: numpy only).

The simulators cast an *ideal* scan: 360 beams, beam i at i degrees CCW from base_scan +x,
``inf`` where nothing is within range (REP-117). A real Burger publishes something else,
depending on its lidar and driver; a :class:`LidarModel` turns the ideal scan into the fields
of the sensor_msgs/LaserScan that driver would publish:

``ideal``
    The ideal scan itself: 360 beams, angle_min 0, angle_increment 2 pi / 360, angle_max
    2 pi - 1 degree, range 0.12-3.5 m, ``inf`` for no return; intensity 1.0 where a beam
    hits, 0.0 elsewhere.
``gazebo`` (turtlebot3_gazebo's Burger, gz gpu_lidar through ros_gz_bridge, jazzy)
    The SDF's 360 samples from min_angle 0 to max_angle 6.28: angle_increment = 6.28 / 359
    (about 2 pi / 359, so the beams are slightly more than one degree apart and the last one
    lies at 6.28 rad, where the ideal scan's lies at 359 degrees), range 0.12-3.5 m, ``inf``
    where nothing is within range. Each beam reads the ideal beam nearest its angle.
``lds01`` (LDS-01, hls_lfcd_lds_driver)
    360 beams, angle_min 0, angle_max 2 pi - 1 degree, range_min 0.12, range_max 3.5.
    Ranges are millimetre counts / 1000, **0.0 means no return** (the driver has no NaN or
    inf), and a reading below range_min also reads 0.0. scan_time is one revolution and
    time_increment = scan_time / 360.
``lds02`` (LDS-02, ld08_driver)
    The sensor samples at 2300 Hz while it spins at a speed that drifts from scan to scan
    (here a bounded random walk of 2390-2500 deg/s), so angle_increment = speed / 2300
    degrees (about 1.04-1.09 degrees) and the beam count changes from scan to scan (about
    330-345). Points with no return, and isolated near points (< 1 m, the driver's spurious-
    point filter) are removed; the survivors are sorted by angle; angle_min / angle_max are the
    first / last surviving point's angle (about 0.5 / 359.5 degrees), converted with the
    driver's pi = 3.14159; each point goes to bin floor((angle - angle_min) / increment), the
    nearest point wins a bin, **empty bins are NaN** in ranges and intensities. range_min 0.0,
    range_max 100.0, scan_time = 360 / speed, time_increment = scan_time / ((angle_max -
    angle_min) / angle_increment). Intensities are the point confidence (0-255).
``lds03`` (LDS-03 = COIN-D4, coin_d4_driver, jazzy branch)
    The driver collects one revolution of N measurement nodes (N < 800, changing from scan
    to scan with the rotation speed, about 10 Hz), then publishes angle_min 0, angle_max
    2 pi and angle_increment = 2 pi / N, but only **N - 1 ranges** (its loop skips node 0),
    so angle_max is one increment beyond the last beam. Ranges are millimetre counts / 1000;
    a point at 0.15 m or nearer with a weak return (intensity <= 65), which includes every
    point with no return (distance 0), is **NaN**, and so is a point with an invalid angle.
    range_min 0.10, range_max 100.0, scan_time one revolution, time_increment =
    scan_time / (N - 1). Intensities are the return quality (0-254; 255 flags a special
    point). The node count per revolution is not in the driver's source (it comes from the
    sensor); this model draws N from 430-470 per scan (about 0.8 degrees per beam), and
    gives points within 0.15 m a weak return (the sensor measures from 0.10 m).

The point ranges of a model come from the ideal beam nearest each point's angle; intensities
are synthetic (not calibrated against a real sensor). A consumer must bin beams by
``angle_min + i * angle_increment``, never by index, and treat 0.0, NaN and inf as "no
reading" -- which is why training code may want to randomise over these models.

Every model draws its randomness (LDS-02 speed and phase, confidences) from its own numpy
Generator seeded at construction: same seed, same sequence of scans.
"""
import dataclasses
import math
from typing import Optional, Sequence

import numpy as np

#: The lidar models a sim can reproduce.
LIDAR_MODELS = ('ideal', 'gazebo', 'lds01', 'lds02', 'lds03')
#: turtlebot3_gazebo's Burger lidar: samples and max_angle [rad] (min_angle 0) of its SDF.
GAZEBO_SAMPLES = 360
GAZEBO_MAX_ANGLE = 6.28

#: LDS-02 sample rate [Hz] (ld08_driver: angle step = speed / 2300 degrees).
LDS02_SAMPLE_RATE = 2300.0
#: LDS-02 rotation speed range [deg/s] of the simulated drift (a beam count of about 330-345).
LDS02_SPEED_RANGE = (2390.0, 2500.0)
#: LDS-02 near-point filter: isolated points closer than this are removed [m].
LDS02_NEAR_FILTER_RANGE = 1.0
#: ld08_driver's degree -> radian factor (it uses pi = 3.14159).
LDS02_DEG_TO_RAD = 3.14159 / 180.0
#: LDS-03 measurement nodes per revolution drawn per scan (the driver's buffer holds < 800).
LDS03_NODES_RANGE = (430, 470)
#: coin_d4_driver: a point this near [m] with a return quality up to LDS03_WEAK is NaN.
LDS03_NEAR = 0.15
LDS03_WEAK = 65


@dataclasses.dataclass(frozen=True)
class ScanFields:
    """The variable fields of one sensor_msgs/LaserScan (units: rad, m, s)."""

    ranges: np.ndarray
    intensities: np.ndarray
    angle_min: float
    angle_max: float
    angle_increment: float
    range_min: float
    range_max: float
    time_increment: float
    scan_time: float

    @property
    def angles(self) -> np.ndarray:
        """Angle [rad] of each beam: angle_min + i * angle_increment."""
        return self.angle_min + np.arange(len(self.ranges)) * self.angle_increment


class LidarModel:
    """Turn ideal 360-beam scans into one driver's LaserScan fields (see the module docstring).

    Args:
        name: ``ideal``, ``gazebo``, ``lds01``, ``lds02`` or ``lds03``.
        range_min: the simulated sensor's shortest range [m] (LDS-01: 0.12).
        range_max: the simulated sensor's longest range [m] (LDS-01: 3.5).
        seed: seed of the model's own random generator.
    """

    def __init__(self, name: str = 'ideal', range_min: float = 0.12, range_max: float = 3.5,
                 seed: Optional[int] = 0) -> None:
        if name not in LIDAR_MODELS:
            raise ValueError('lidar_model must be one of %s, got %r'
                             % (', '.join(LIDAR_MODELS), name))
        if not (0 < range_min < range_max and math.isfinite(range_max)):
            raise ValueError('lidar ranges must satisfy 0 < range_min < range_max, got %r, %r'
                             % (range_min, range_max))
        self.name = name
        self.range_min = float(range_min)
        self.range_max = float(range_max)
        self._rng = np.random.default_rng(seed)
        self._speed = float(np.mean(LDS02_SPEED_RANGE))

    def convert(self, ideal: Sequence[float], scan_time: float = 0.2) -> ScanFields:
        """Return the LaserScan fields for one ideal scan.

        Args:
            ideal: 360 ranges [m], beam i at i degrees CCW, ``inf`` for no return.
            scan_time: seconds per scan of the ideal and LDS-01 models (the LDS-02 has its own
                rotation speed).
        """
        ranges = np.asarray(ideal, dtype=np.float64).reshape(-1)
        if len(ranges) != 360:
            raise ValueError('an ideal scan has 360 beams (one per degree), got %d'
                             % len(ranges))
        if self.name == 'ideal':
            return self._ideal(ranges, scan_time)
        if self.name == 'lds01':
            return self._lds01(ranges, scan_time)
        if self.name == 'lds03':
            return self._lds03(ranges)
        if self.name == 'gazebo':
            return self._gazebo(ranges, scan_time)
        return self._lds02(ranges)

    def _ideal(self, ranges: np.ndarray, scan_time: float) -> ScanFields:
        increment = 2.0 * math.pi / 360
        hit = np.isfinite(ranges)
        return ScanFields(ranges=ranges.astype(np.float32),
                          intensities=hit.astype(np.float32),
                          angle_min=0.0, angle_max=increment * 359, angle_increment=increment,
                          range_min=self.range_min, range_max=self.range_max,
                          time_increment=scan_time / 360, scan_time=scan_time)

    def _lds01(self, ranges: np.ndarray, scan_time: float) -> ScanFields:
        increment = 2.0 * math.pi / 360
        millimetres = np.where(np.isfinite(ranges), np.round(ranges * 1000.0), 0.0)
        out = millimetres / 1000.0
        out[out < self.range_min] = 0.0
        # Raw 16-bit return strength: stronger for nearer surfaces, 0 with no return.
        strength = np.where(out > 0, 3000.0 / (1.0 + out) + self._rng.normal(0, 50, 360), 0.0)
        return ScanFields(ranges=out.astype(np.float32),
                          intensities=np.clip(np.round(strength), 0, 65535).astype(np.float32),
                          angle_min=0.0, angle_max=2.0 * math.pi - increment,
                          angle_increment=increment, range_min=0.12, range_max=3.5,
                          time_increment=scan_time / 360, scan_time=scan_time)

    def _lds02(self, ranges: np.ndarray) -> ScanFields:
        low, high = LDS02_SPEED_RANGE
        self._speed = float(np.clip(self._speed + self._rng.normal(0.0, 15.0), low, high))
        speed = self._speed                                  # deg/s
        step = speed / LDS02_SAMPLE_RATE                     # deg between points
        phase = self._rng.uniform(0.0, step)
        point_deg = phase + step * np.arange(int(math.ceil((360.0 - phase) / step)))
        point_deg = point_deg[point_deg < 360.0]
        beam = np.rint(point_deg).astype(np.int64) % 360
        distance = np.round(ranges[beam] * 1000.0) / 1000.0  # mm counts; inf: no return
        keep = np.isfinite(distance)
        keep &= ~self._isolated_near(distance)
        confidence = np.clip(np.round(self._rng.normal(200.0, 15.0, len(distance))), 0, 255)
        increment = step * LDS02_DEG_TO_RAD
        # The scan's angles come from the revolution's points (the driver's packet angles),
        # returns or not: points without a return only leave their bins empty (NaN).
        angle_min = float(point_deg[0] * LDS02_DEG_TO_RAD)
        angle_max = float(point_deg[-1] * LDS02_DEG_TO_RAD)
        point_deg, distance, confidence = point_deg[keep], distance[keep], confidence[keep]
        span = (angle_max - angle_min) / increment
        count = int(math.ceil(span))
        out = np.full(count, np.nan)
        strength = np.full(count, np.nan)
        index = ((point_deg * LDS02_DEG_TO_RAD - angle_min) / increment).astype(np.int64)
        for i, r, c in zip(index, distance, confidence):
            if i < count and not (r >= out[i]):     # the nearest point wins (NaN: empty)
                out[i], strength[i] = r, c
        scan_time = 360.0 / speed
        return ScanFields(ranges=out.astype(np.float32), intensities=strength.astype(np.float32),
                          angle_min=angle_min, angle_max=angle_max, angle_increment=increment,
                          range_min=0.0, range_max=100.0,
                          time_increment=scan_time / span if span > 0 else 0.0,
                          scan_time=scan_time)

    def _gazebo(self, ranges: np.ndarray, scan_time: float) -> ScanFields:
        increment = GAZEBO_MAX_ANGLE / (GAZEBO_SAMPLES - 1)
        beam_deg = np.degrees(increment * np.arange(GAZEBO_SAMPLES))
        out = ranges[np.rint(beam_deg).astype(np.int64) % 360]
        return ScanFields(ranges=out.astype(np.float32),
                          intensities=np.zeros(GAZEBO_SAMPLES, dtype=np.float32),
                          angle_min=0.0, angle_max=GAZEBO_MAX_ANGLE, angle_increment=increment,
                          range_min=0.12, range_max=3.5,
                          time_increment=scan_time / GAZEBO_SAMPLES, scan_time=scan_time)

    def _lds03(self, ranges: np.ndarray) -> ScanFields:
        low, high = LDS03_NODES_RANGE
        nodes = int(self._rng.integers(low, high + 1))
        increment = 2.0 * math.pi / nodes
        beam_deg = np.degrees(increment * np.arange(nodes - 1))  # N - 1 published beams
        ideal = ranges[np.rint(beam_deg).astype(np.int64) % 360]
        distance = np.where(np.isfinite(ideal), np.round(ideal * 1000.0) / 1000.0, 0.0)
        # Return quality: strong from a surface in range; weak inside the sensor's blind
        # zone (it measures from 0.10 m), zero with no return.
        strong = np.clip(np.round(self._rng.normal(180.0, 20.0, nodes - 1)), 66, 254)
        weak = np.clip(np.round(self._rng.normal(30.0, 10.0, nodes - 1)), 0, LDS03_WEAK)
        quality = np.where(distance > LDS03_NEAR, strong, np.where(distance > 0, weak, 0.0))
        weak_near = (distance <= LDS03_NEAR) & (quality <= LDS03_WEAK)
        out = np.where(weak_near, np.nan, distance)
        scan_time = 1.0 / float(self._rng.uniform(9.7, 10.3))
        return ScanFields(ranges=out.astype(np.float32),
                          intensities=np.where(weak_near, 0.0, quality).astype(np.float32),
                          angle_min=0.0, angle_max=2.0 * math.pi, angle_increment=increment,
                          range_min=0.10, range_max=100.0,
                          time_increment=scan_time / (nodes - 1), scan_time=scan_time)

    @staticmethod
    def _isolated_near(distance: np.ndarray) -> np.ndarray:
        """Points nearer than 1 m with no neighbour within 0.1 m: spurious returns."""
        near = np.isfinite(distance) & (distance < LDS02_NEAR_FILTER_RANGE)
        before = np.roll(distance, 1)
        after = np.roll(distance, -1)
        with np.errstate(invalid='ignore'):
            lonely = ~(np.abs(before - distance) < 0.1) & ~(np.abs(after - distance) < 0.1)
        return near & lonely
