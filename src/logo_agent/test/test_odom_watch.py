"""OdomWatch: an odometry reset (a jump, a gap) holds the robot until odom is continuous."""
import math

from logo_agent.tasks.odom_watch import OdomWatch, OdomWatchConfig
import pytest

PERIOD = 0.05  # turtlebot3_node publishes odom at 20 Hz


def drive(watch, start, t0, seconds, v=0.22, w=0.0):
    """Feed odom of a robot driving at (v, w) from pose ``start`` at time t0; return the end."""
    x, y, yaw = start
    t = t0
    events = []
    for _ in range(int(round(seconds / PERIOD))):
        t += PERIOD
        x += v * math.cos(yaw) * PERIOD
        y += v * math.sin(yaw) * PERIOD
        yaw += w * PERIOD
        events.append(watch.update((x, y, yaw), t))
    return (x, y, yaw), t, events


def test_driving_and_turning_at_full_speed_is_continuous():
    watch = OdomWatch()
    pose, t, events = drive(watch, (0.0, 0.0, 0.0), 0.0, 2.0, v=0.22, w=2.84)
    assert events == [None] * len(events) and watch.holding(t) == ''


def test_a_reset_to_the_origin_holds_until_odom_has_been_continuous_for_settle():
    watch = OdomWatch(OdomWatchConfig(settle=0.5))
    pose, t, _ = drive(watch, (0.0, 0.0, 0.0), 0.0, 5.0)  # 1.1 m ahead
    t += PERIOD
    event = watch.update((0.0, 0.0, 0.0), t)  # reset_odometry: back to the origin
    assert event and 'jumped 1.10 m' in event
    assert watch.holding(t) == 'odom jump'
    _, t2, events = drive(watch, (0.0, 0.0, 0.0), t, 0.45, v=0.0)
    assert events == [None] * len(events)  # one event per hold, not one per message
    assert watch.holding(t2) == 'odom jump'
    _, t3, _ = drive(watch, (0.0, 0.0, 0.0), t2, 0.1, v=0.0)
    assert watch.holding(t3) == ''


def test_a_turn_the_robot_cannot_make_is_a_jump():
    watch = OdomWatch()
    watch.update((0.0, 0.0, 0.0), 0.0)
    assert 'turned 90 deg' in watch.update((0.0, 0.0, math.pi / 2), PERIOD)


def test_a_gap_holds_even_when_the_pose_did_not_move():
    watch = OdomWatch(OdomWatchConfig(gap=0.5, settle=0.5))
    watch.update((1.0, 0.0, 0.0), 0.0)
    assert 'no odom for 5.00 s' in watch.update((1.0, 0.0, 0.0), 5.0)
    assert watch.holding(5.0) == 'odom gap'
    # Time alone does not end a hold: fresh odom must follow it.
    assert watch.holding(7.0) == 'odom gap'
    watch.update((1.0, 0.0, 0.0), 7.0)  # a gap again: the hold starts over
    assert watch.holding(7.4) == 'odom gap'
    drive(watch, (1.0, 0.0, 0.0), 7.0, 0.5, v=0.0)
    assert watch.holding(7.5) == ''


def test_a_jump_during_a_hold_starts_it_again():
    watch = OdomWatch(OdomWatchConfig(settle=0.5))
    watch.update((0.0, 0.0, 0.0), 0.0)
    watch.update((2.0, 0.0, 0.0), 0.05)
    watch.update((2.0, 0.0, 0.0), 0.40)
    assert watch.update((0.0, 0.0, 0.0), 0.45) is None  # already holding: no new line
    watch.update((0.0, 0.0, 0.0), 0.5)
    assert watch.holding(0.9) == 'odom jump' and watch.holding(0.95) == ''


def test_a_clock_that_does_not_advance_is_ignored():
    watch = OdomWatch()
    watch.update((0.0, 0.0, 0.0), 1.0)
    assert watch.update((5.0, 0.0, 0.0), 1.0) is None
    assert watch.update((5.0, 0.0, 0.0), 0.5) is None
    assert watch.holding() == ''


@pytest.mark.parametrize('key', ['max_linear', 'jump_distance', 'jump_angle', 'gap'])
def test_thresholds_must_be_positive_and_the_message_names_the_key(key):
    with pytest.raises(ValueError, match=key):
        OdomWatchConfig(**{key: 0.0})
    with pytest.raises(ValueError, match='settle'):
        OdomWatchConfig(settle=-1.0)
