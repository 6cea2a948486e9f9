"""Scans are read by their geometry (angle_min + i * angle_increment), whatever the driver."""
import collections
import math

from logo_agent.tasks import (
    load_task, nearest_ahead, relative_state, Scan, ScanError, sector_minima,
)
import numpy as np
import pytest


def reference_sector_minima(scan, num_sectors, range_max):
    """Read sectors by index, as the shipped policies were trained (360 beams, 1 degree)."""
    ranges = np.asarray(scan, dtype=np.float64)
    per_sector = ranges.size // num_sectors
    start = int(round(-180.0 / num_sectors * ranges.size / 360.0))
    rotated = np.roll(ranges, -start).reshape(num_sectors, per_sector)
    clipped = np.where(np.isnan(rotated), np.nan, np.minimum(rotated, range_max))
    valid = ~np.isnan(clipped)
    out = np.full(num_sectors, np.nan)
    has = valid.any(axis=1)
    out[has] = np.min(np.where(valid, clipped, np.inf), axis=1)[has]
    return out


def test_the_ideal_layout_reads_exactly_as_before():
    """Regression: the in-process sims' 360-beam scans give the old values bit for bit."""
    rng = np.random.default_rng(0)
    for _ in range(500):
        ranges = rng.uniform(0.12, 5.0, 360)
        ranges[rng.random(360) < 0.3] = np.inf
        single = np.full(360, np.inf)
        single[rng.integers(360)] = rng.uniform(0.12, 3.0)
        for scan in (ranges, single):
            # The old reader left a sector without a return NaN; the env read it as range_max.
            expected = np.nan_to_num(reference_sector_minima(scan, 6, 3.5), nan=3.5)
            np.testing.assert_array_equal(sector_minima(scan, 6, 3.5), expected)
            explicit = Scan(scan, angle_min=0.0, angle_increment=math.radians(1.0))
            np.testing.assert_array_equal(sector_minima(explicit, 6, 3.5), expected)


@pytest.mark.parametrize('backend', ['kinematic', 'bullet'])
def test_sim_env_observations_are_unchanged_bit_for_bit(backend):
    """The obstacle env over the in-process sims observes exactly what the old reader gave."""
    from logo_agent.envs.robot import RobotEnv
    env = RobotEnv('obstacle', backend)
    readings = []
    receive = env.backend.receive

    def recording_receive():
        readings.append(receive())
        return readings[-1]

    env.backend.receive = recording_receive
    cfg = env.task.config
    rng = np.random.default_rng(0)
    try:
        env.reset(seed=3)
        for _ in range(80):
            obs, _, terminated, truncated, _ = env.step(int(rng.integers(15)))
            reading = readings[-1]
            pose = env.task.to_task_frame(reading.pose, env._start)
            old = np.concatenate([relative_state(pose, env._waypoint, cfg.boundary),
                                  reference_sector_minima(reading.scan, 6, cfg.lidar_range_max)
                                  .astype(np.float32)])
            old = np.clip(np.nan_to_num(old, nan=cfg.lidar_range_max),
                          env.observation_space.low, env.observation_space.high)
            np.testing.assert_array_equal(obs, old)
            if terminated or truncated:
                env.reset()
    finally:
        env.close()


def cylinder_scan(beams, angle_min, increment, bearing_deg, distance, empty, width_deg=8.0,
                  range_min=0.0, range_max=math.inf):
    """Return a scan that sees one object at ``bearing_deg``, ``empty`` everywhere else."""
    angles = np.degrees(angle_min + np.arange(beams) * increment)
    offset = (angles - bearing_deg + 180.0) % 360.0 - 180.0
    ranges = np.where(np.abs(offset) <= width_deg / 2, distance, empty)
    return Scan(ranges, angle_min, increment, range_min, range_max)


@pytest.mark.parametrize('bearing, sector', [(0.0, 0), (25.0, 0), (-25.0, 0), (60.0, 1),
                                             (100.0, 2), (180.0, 3), (-100.0, 4), (-60.0, 5)])
def test_an_object_lands_in_its_sector_for_every_driver_layout(bearing, sector):
    expected = np.full(6, 3.5)
    expected[sector] = 0.8
    one_deg = math.radians(1.0)
    layouts = {
        'LDS-01: 360 beams from 0, 0.0 = no return': cylinder_scan(
            360, 0.0, one_deg, bearing, 0.8, 0.0, range_min=0.12, range_max=3.5),
        'LDS-02: 337 beams from 0.5 deg, NaN bins': cylinder_scan(
            337, math.radians(0.5), math.radians(359.0 / 337), bearing, 0.8, np.nan,
            range_max=100.0),
        'LDS-02: 331 beams': cylinder_scan(
            331, math.radians(0.4), math.radians(359.2 / 331), bearing, 0.8, np.nan,
            range_max=100.0),
        'LDS-03: 451 beams over 2 pi / 452, NaN': cylinder_scan(
            451, 0.0, 2 * math.pi / 452, bearing, 0.8, np.nan, range_min=0.10,
            range_max=100.0),
        'Gazebo: -pi..pi, +inf': cylinder_scan(
            720, -math.pi, math.radians(0.5), bearing, 0.8, np.inf, range_min=0.12,
            range_max=3.5),
        'clockwise lidar: negative increment': cylinder_scan(
            360, math.radians(10.0), -one_deg, bearing, 0.8, np.inf),
    }
    for name, scan in layouts.items():
        np.testing.assert_allclose(sector_minima(scan, 6, 3.5), expected, err_msg=name)


def test_readings_that_saw_nothing_read_the_maximum_range():
    ranges = np.full(360, 2.0)
    ranges[0] = 0.0       # LDS-01 no return
    ranges[1] = 0.05      # below range_min
    ranges[2] = np.nan
    ranges[3] = np.inf
    ranges[4] = 4.0       # above range_max
    ranges[5] = -0.3      # garbage
    ranges[30:90] = 0.0   # sector 1 saw nothing but
    ranges[60] = 3.0      # a return beyond the task's 2.5 m: it reads 2.5
    ranges[90:150] = 0.0  # sector 2 saw nothing at all
    scan = Scan(ranges, 0.0, math.radians(1.0), 0.12, 3.5)
    out = sector_minima(scan, 6, 2.5)
    np.testing.assert_array_equal(out, [2.0, 2.5, 2.5, 2.0, 2.0, 2.0])
    ranges[6] = -np.inf   # REP-117: too close to measure
    assert sector_minima(scan, 6, 2.5)[0] == 0.0


def test_a_scan_is_unusable_only_as_a_whole():
    # Nothing in range anywhere (open space) is a usable scan.
    np.testing.assert_array_equal(sector_minima(Scan(np.full(340, np.nan), 0.01, 0.0185),
                                                6, 3.5), np.full(6, 3.5))
    with pytest.raises(ScanError, match='fewer than 10'):  # a 90-degree field of view
        sector_minima(Scan(np.ones(90), -math.pi / 4, math.radians(1.0)), 6, 3.5)
    with pytest.raises(ScanError, match='angle_increment'):
        sector_minima(Scan(np.ones(360), 0.0, 0.0), 6, 3.5)
    with pytest.raises(ScanError, match='1-D'):
        sector_minima(np.ones((2, 180)), 6, 3.5)


def test_nearest_ahead_counts_returns_within_the_cone_only():
    scan = cylinder_scan(360, 0.0, math.radians(1.0), 20.0, 0.3, 0.0, width_deg=2.0,
                         range_min=0.12, range_max=3.5)
    assert nearest_ahead(scan, math.radians(30.0)) == pytest.approx(0.3)
    assert nearest_ahead(scan, math.radians(15.0)) == math.inf  # outside the cone
    reversed_scan = cylinder_scan(360, 0.0, -math.radians(1.0), 20.0, 0.3, np.nan,
                                  width_deg=2.0)
    assert nearest_ahead(reversed_scan, math.radians(30.0)) == pytest.approx(0.3)
    assert nearest_ahead(np.full(360, 0.0), math.radians(30.0)) == math.inf


def test_lds01_no_return_is_not_a_collision():
    task = load_task('obstacle')
    scan = Scan(np.zeros(360), 0.0, math.radians(1.0), 0.12, 3.5)
    assert not task.collision_from_scan(scan)
    scan.ranges[10] = 0.13
    assert task.collision_from_scan(scan)


Sample = collections.namedtuple('Sample', 'time pose twist scan goal command scan_geometry')


def test_bag_samples_are_read_with_their_scan_geometry():
    task = load_task('obstacle')
    # An LDS-02-like scan recorded CW from 90 degrees: the object at 0 degrees is beam 90.
    ranges = np.full(336, np.nan, dtype=np.float32)
    ranges[90] = 0.7
    sample = Sample(0.0, np.array([0.0, 0.0, math.pi / 2]), np.zeros(2), ranges,
                    np.array([0.0, 1.0, 0.0]), np.zeros(2),
                    (math.pi / 2, -math.radians(1.0), 0.0, 100.0))
    obs = task.observation_from_sample(sample)
    np.testing.assert_allclose(obs[3:], [0.7, 3.5, 3.5, 3.5, 3.5, 3.5], rtol=1e-6)
    narrow = sample._replace(scan=ranges[:40])
    assert task.observation_from_sample(narrow) is None  # unusable: skipped
