"""Lidar models: each one publishes its driver's LaserScan conventions (no ROS graph).

The expectations are the drivers' (hls_lfcd_lds_driver for the LDS-01, ld08_driver for the
LDS-02, coin_d4_driver for the LDS-03), not this package's: 0.0 for no return on the LDS-01,
NaN bins and a beam count that changes from scan to scan on the LDS-02, N - 1 beams over an
increment of 2 pi / N with NaN for no return on the LDS-03.
"""
import math

import numpy as np
import pytest
from turtlebot_sim.bullet import BulletSim
from turtlebot_sim.lidar_models import LIDAR_MODELS, LidarModel


def room_scan() -> np.ndarray:
    """Return an ideal scan of a small scene.

    A wall 2 m ahead over +-30 degrees, a post 0.08 m away at 90 degrees (below range_min), a
    close box at 180 degrees (0.6 m over 20 degrees), nothing elsewhere.
    """
    scan = np.full(360, np.inf)
    deg = np.arange(360)
    ahead = (deg <= 30) | (deg >= 330)
    scan[ahead] = 2.0 / np.cos(np.radians(deg[ahead]))
    scan[90] = 0.08
    scan[170:191] = 0.6
    return scan


def test_ideal_is_the_simulated_scan() -> None:
    scan = room_scan()
    fields = LidarModel('ideal').convert(scan, scan_time=0.2)
    assert len(fields.ranges) == len(fields.intensities) == 360
    np.testing.assert_array_equal(fields.ranges, scan.astype(np.float32))
    assert fields.angle_min == 0.0
    assert fields.angle_increment == pytest.approx(math.radians(1.0))
    assert fields.angle_max == pytest.approx(math.radians(359.0))
    assert (fields.range_min, fields.range_max) == (0.12, 3.5)
    assert fields.scan_time == 0.2 and fields.time_increment == pytest.approx(0.2 / 360)
    np.testing.assert_array_equal(fields.intensities, np.isfinite(scan).astype(np.float32))


def test_lds01_reads_zero_for_no_return_and_below_range_min() -> None:
    scan = room_scan()
    fields = LidarModel('lds01').convert(scan, scan_time=0.2)
    r = np.asarray(fields.ranges, dtype=np.float64)
    assert len(r) == len(fields.intensities) == 360
    assert fields.angle_min == 0.0
    assert fields.angle_increment == pytest.approx(2 * math.pi / 360)
    assert fields.angle_max == pytest.approx(2 * math.pi - 2 * math.pi / 360)
    assert (fields.range_min, fields.range_max) == (0.12, 3.5)
    assert fields.scan_time == 0.2 and fields.time_increment == pytest.approx(0.2 / 360)
    assert np.isfinite(r).all()                           # no NaN, no inf: ever
    assert (r[np.isinf(scan)] == 0.0).all()               # no return
    assert r[90] == 0.0                                   # 0.08 m < range_min
    np.testing.assert_allclose(r[0:31], scan[0:31], atol=5e-4)   # millimetre counts
    np.testing.assert_allclose(r[170:191], 0.6, atol=5e-4)
    np.testing.assert_allclose(r * 1000, np.round(r * 1000), atol=1e-3)   # whole mm
    assert (np.asarray(fields.intensities)[r == 0.0] == 0.0).all()
    assert (np.asarray(fields.intensities)[r > 0.0] > 0.0).all()


def test_lds02_beam_count_changes_and_empty_bins_are_nan() -> None:
    scan = room_scan()
    model = LidarModel('lds02', seed=4)
    counts, mins, maxs, increments = [], [], [], set()
    for _ in range(40):
        f = model.convert(scan)
        r = np.asarray(f.ranges, dtype=np.float64)
        counts.append(len(r))
        increments.add(f.angle_increment)
        mins.append(math.degrees(f.angle_min) * math.pi / 3.14159)
        maxs.append(math.degrees(f.angle_max) * math.pi / 3.14159)
        assert len(f.intensities) == len(r)
        # Increment = rotation speed / 2300 Hz; a revolution takes 360 / speed.
        speed = 360.0 / f.scan_time
        assert math.degrees(f.angle_increment) * math.pi / 3.14159 == \
            pytest.approx(speed / 2300.0)
        assert len(r) == math.ceil((f.angle_max - f.angle_min) / f.angle_increment)
        assert f.time_increment == pytest.approx(
            f.scan_time / ((f.angle_max - f.angle_min) / f.angle_increment))
        assert (f.range_min, f.range_max) == (0.0, 100.0)
        # No 0.0 and no inf: a missing point is a NaN bin (in ranges and intensities).
        assert not (r == 0.0).any() and not np.isinf(r).any()
        assert np.isnan(r).sum() > len(r) / 2
        np.testing.assert_array_equal(np.isnan(r), np.isnan(np.asarray(f.intensities)))
        conf = np.asarray(f.intensities)[~np.isnan(r)]
        assert ((conf >= 0) & (conf <= 255)).all()
        # Binned by angle: the wall ahead reads 2 m / cos(bearing).
        bearing = np.degrees(f.angles)
        wall = ~np.isnan(r) & ((bearing < 25) | (bearing > 335))
        assert wall.sum() >= 30        # (float bin indices: two points may share a bin)
        expected = 2.0 / np.cos(np.radians(bearing[wall]))
        np.testing.assert_allclose(r[wall], expected, atol=0.04)
        box = ~np.isnan(r) & (bearing > 172) & (bearing < 188)
        np.testing.assert_allclose(r[box], 0.6, atol=1e-3)
        # The isolated near point (the 0.08 m post) is filtered out.
        assert np.isnan(r[np.abs(bearing - 90) < 2]).all()
    assert 328 <= min(counts) and max(counts) <= 347
    assert len(set(counts)) >= 3                          # it changes from scan to scan
    assert len(increments) >= 20                          # the rotation speed drifts
    assert 0.0 <= min(mins) and max(mins) < 1.2           # first point: about 0.5 degrees
    assert 358.8 < min(maxs) and max(maxs) < 360.0        # last point: about 359.5 degrees


def test_lds03_publishes_one_beam_fewer_than_its_increment_and_nan_for_no_return() -> None:
    scan = room_scan()
    model = LidarModel('lds03', seed=3)
    counts = []
    for _ in range(30):
        f = model.convert(scan)
        r = np.asarray(f.ranges, dtype=np.float64)
        nodes = round(2 * math.pi / f.angle_increment)
        counts.append(len(r))
        assert len(r) == nodes - 1 == len(f.intensities)   # the driver's loop skips node 0
        assert (f.angle_min, f.angle_max) == (0.0, pytest.approx(2 * math.pi))
        assert (f.range_min, f.range_max) == (0.10, 100.0)
        assert f.time_increment == pytest.approx(f.scan_time / (nodes - 1))
        assert 0.09 < f.scan_time < 0.11                      # about 10 Hz
        # No 0.0 and no inf: nothing returned, or a weak point within 0.15 m, is NaN.
        assert not (r == 0.0).any() and not np.isinf(r).any()
        bearing = np.degrees(f.angles)
        assert np.isnan(r[np.abs(bearing - 90) < 0.5]).all()  # the 0.08 m post
        assert np.isnan(r[(bearing > 40) & (bearing < 80)]).all()
        # Read by angle: the wall ahead at 2 m / cos(bearing), the box behind at 0.6 m.
        wall = ~np.isnan(r) & ((bearing < 25) | (bearing > 335))
        assert wall.sum() >= 50
        np.testing.assert_allclose(r[wall], 2.0 / np.cos(np.radians(bearing[wall])), atol=0.04)
        box = (bearing > 172) & (bearing < 188)
        np.testing.assert_allclose(r[box], 0.6, atol=1e-3)
        np.testing.assert_allclose(r[~np.isnan(r)] * 1000, np.round(r[~np.isnan(r)] * 1000),
                                   atol=1e-3)                 # whole millimetres
    assert 429 <= min(counts) and max(counts) <= 469 and len(set(counts)) >= 5


def test_gazebo_spaces_360_beams_over_6_28_rad_as_the_burger_sdf() -> None:
    f = LidarModel('gazebo').convert(room_scan())
    r = np.asarray(f.ranges, dtype=np.float64)
    assert len(r) == 360 and f.angle_min == 0.0
    assert f.angle_increment == pytest.approx(6.28 / 359) and f.angle_max == 6.28
    assert f.angle_increment > math.radians(1.0)          # about 2 pi / 359, not 1 degree
    assert (f.range_min, f.range_max) == (0.12, 3.5)
    bearing = np.degrees(f.angles)
    assert np.isinf(r[(bearing > 40) & (bearing < 80)]).all()   # +inf: nothing in range
    wall = (bearing < 25) | (bearing > 335)
    np.testing.assert_allclose(r[wall], 2.0 / np.cos(np.radians(bearing[wall])), atol=0.04)
    # Beam 359 lies at 6.28 rad (359.8 degrees), where the ideal scan's beam 359 lies at 359.
    assert bearing[-1] == pytest.approx(math.degrees(6.28))


def test_lds02_angles_span_the_revolution_in_an_open_room() -> None:
    # Open space ahead and behind (no returns), one object at 90..120 degrees: the scan's
    # geometry still comes from the revolution (its first point within a step of 0 degrees),
    # not from the first and last return, so every 60-degree sector holds its beams.
    model = LidarModel('lds02', seed=1)
    ideal = np.full(360, np.inf)
    ideal[90:121] = 0.8
    for _ in range(50):
        fields = model.convert(ideal)
        step = math.degrees(fields.angle_increment)       # about 1 degree
        assert math.degrees(fields.angle_min) < step      # the revolution's first point
        assert math.degrees(fields.angle_max) > 360.0 - 2 * step
        index = np.arange(len(fields.ranges))
        angles = np.degrees(fields.angle_min + fields.angle_increment * index)
        hits = np.isfinite(fields.ranges)
        assert np.all((angles[hits] > 88.0) & (angles[hits] < 122.0))
        assert np.isnan(fields.ranges[angles < 60.0]).all()


@pytest.mark.parametrize('name', LIDAR_MODELS)
def test_models_are_deterministic_per_seed(name) -> None:
    scan = room_scan()
    a, b, c = LidarModel(name, seed=1), LidarModel(name, seed=1), LidarModel(name, seed=2)
    runs = [[m.convert(scan) for _ in range(3)] for m in (a, b, c)]
    for x, y in zip(runs[0], runs[1]):
        np.testing.assert_array_equal(x.ranges, y.ranges)
        np.testing.assert_array_equal(x.intensities, y.intensities)
        assert x.angle_min == y.angle_min and x.angle_increment == y.angle_increment
    if name in ('lds02', 'lds03'):
        assert any(len(x.ranges) != len(z.ranges) or x.angle_min != z.angle_min
                   for x, z in zip(runs[0], runs[2]))


def test_bad_model_and_bad_scan_are_clear() -> None:
    with pytest.raises(ValueError,
                       match='lidar_model must be one of ideal, gazebo, lds01, lds02, lds03'):
        LidarModel('lds04')
    with pytest.raises(ValueError, match='360 beams'):
        LidarModel('lds01').convert(np.ones(180))


def test_bullet_sim_exposes_the_model_without_changing_its_scan() -> None:
    plain = BulletSim(world='obstacle', lidar_noise_std=0.0, start_pose=(0.0, 0.0, 0.0))
    lds = BulletSim(world='obstacle', lidar_noise_std=0.0, start_pose=(0.0, 0.0, 0.0),
                    lidar_model='lds01')
    try:
        for sim in (plain, lds):
            sim.reset()
            for _ in range(3):
                sim.step(np.array([[0.1, 0.2]]))
        np.testing.assert_array_equal(plain.state.scan, lds.state.scan)   # still ideal
        fields = lds.laser_scan()
        r = np.asarray(fields.ranges)
        assert len(r) == 360 and (r[np.isinf(lds.state.scan[0])] == 0.0).all()
        assert 0.3 < r[np.argmin(np.where(r > 0, r, np.inf))] < 0.5      # the cylinder
        assert plain.laser_scan().range_max == 3.5 and np.isinf(plain.laser_scan().ranges).any()
    finally:
        plain.close()
        lds.close()
