"""The policy node's decision logic (no ROS): safety stops, waypoint sequencing, clamping."""
import math

from logo_agent.core.inference import NumpyPolicy
from logo_agent.core.paths import pretrained
from logo_agent.experiments.ship import choose_action_selection, ship_policy
from logo_agent.tasks import load_task, Scan
from logo_agent.tasks.controller import ControllerConfig, parse_waypoints, PolicyController
import numpy as np
import pytest


START = (0.0, 0.0, math.pi / 2)


class GoStraight:
    """A stand-in policy that records what it saw and asks for more than the limits."""

    def __init__(self, command=(0.5, -5.0)):
        self.seen = []
        self.cmd = command

    def command(self, obs):
        self.seen.append(np.asarray(obs))
        return np.asarray(self.cmd)


def make(task='waypoint', **kw):
    policy = GoStraight()
    return PolicyController(load_task(task), ControllerConfig(**kw), policy), policy


def test_stops_until_odom_and_goal_arrive_then_clamps():
    ctl, policy = make()
    assert ctl.decide(0.0).reason == 'odom stale'
    ctl.on_odom(START, 0.0)
    assert ctl.decide(0.1).reason == 'no goal'
    ctl.set_goals([(0.0, 1.0)])
    d = ctl.decide(0.2)
    assert d.driving and d.command == (0.22, -2.84)  # clamped to the Burger limits
    np.testing.assert_allclose(policy.seen[-1], [0.0, -0.5, 0.0], atol=1e-6)


def test_stale_and_invalid_odom_stop():
    ctl, _ = make(sensor_timeout=0.5)
    ctl.set_goals([(0.0, 1.0)])
    ctl.on_odom(START, 10.0)
    assert ctl.decide(10.5).driving
    d = ctl.decide(10.51)
    assert not d.driving and d.command == (0.0, 0.0) and d.reason == 'odom stale'
    ctl.on_odom((np.nan, 0.0, 0.0), 11.0)
    assert ctl.decide(11.0).reason == 'odom invalid'


def test_a_finished_run_keeps_reporting_goal_reached_when_odom_stops():
    """After the last waypoint the robot is stopped; sensors going quiet do not change that.

    A lockstep sim publishes odom only when commanded, so once the one stop command is out its
    odom goes stale; a status watcher that joins late must still read what happened.
    """
    ctl, _ = make(sensor_timeout=0.5)
    ctl.set_goals([(0.0, 1.0)])
    ctl.on_odom((0.0, 1.0, math.pi / 2), 1.0)
    d = ctl.decide(1.0)
    assert d.reason == 'goal reached' and d.command == (0.0, 0.0)
    d = ctl.decide(5.0)  # no odom for 4 s
    assert d.reason == 'goal reached' and not d.driving and d.command == (0.0, 0.0)
    ctl.set_goals([(0.0, 2.0)])  # a new goal on stale odom does not drive
    assert ctl.decide(5.1).reason == 'odom stale'


def test_a_repeated_stamp_is_not_fresh_data():
    """A driver re-sending its last odom (same stamp) at full rate still counts as stale."""
    ctl, _ = make('obstacle', sensor_timeout=0.5)
    ctl.set_goals([(0.0, 1.0)])
    scan = np.full(360, 2.0)
    ctl.on_odom(START, 0.0, stamp=7_000_000_000)
    ctl.on_scan(scan, 0.0, stamp=7_000_000_000)
    assert ctl.decide(0.1).driving
    for k in range(1, 11):  # 1 s of odom at 10 Hz, all with the first stamp
        ctl.on_odom(START, 0.1 * k, stamp=7_000_000_000)
        ctl.on_scan(scan, 0.1 * k, stamp=7_000_000_000 + 100_000_000 * k)
    assert ctl.decide(1.0).reason == 'odom stale'
    ctl.on_odom(START, 1.0, stamp=8_000_000_000)  # new data: drive again
    assert ctl.decide(1.0).driving
    # the scan repeats its stamp while odom advances: stale scan
    for k in range(1, 7):
        ctl.on_odom(START, 1.0 + 0.1 * k, stamp=8_000_000_000 + 100_000_000 * k)
        ctl.on_scan(scan, 1.0 + 0.1 * k, stamp=8_000_000_000)
    assert ctl.decide(1.6).reason == 'scan stale'
    # unstamped publishers (stamp 0) and stamps that go back (a sim reset) are fresh
    for k in range(1, 11):
        ctl.on_odom(START, 2.0 + 0.1 * k, stamp=0)
        ctl.on_scan(scan, 2.0 + 0.1 * k, stamp=10_000_000_000 - 100_000_000 * k)
    assert ctl.decide(3.0).driving


def test_obstacle_task_needs_a_fresh_valid_scan():
    ctl, policy = make('obstacle', sensor_timeout=0.3)
    ctl.set_goals([(0.0, 1.0)])
    ctl.on_odom(START, 0.0)
    assert ctl.decide(0.0).reason == 'scan stale'
    scan = np.full(360, 2.0)
    ctl.on_scan(scan, 0.0)
    assert ctl.decide(0.1).driving and policy.seen[-1].shape == (9,)
    ctl.on_odom(START, 0.5)
    assert ctl.decide(0.5).reason == 'scan stale'
    # A 90-degree field of view cannot vouch for all six sectors: unusable as a whole.
    narrow = Scan(np.full(90, 2.0), angle_min=-math.pi / 4, angle_increment=math.radians(1))
    ctl.on_scan(narrow, 0.5)
    assert ctl.decide(0.5).reason == 'scan invalid'


def test_waypoints_are_tracked_in_order_in_their_own_frame():
    ctl, policy = make()
    ctl.set_goals(parse_waypoints([0.0, 1.0, 1.0, 1.0]))
    ctl.on_odom(START, 0.0)
    assert ctl.decide(0.0).goal_index == 0
    # Reach the first waypoint facing +x: the second is 1 m straight ahead.
    ctl.on_odom((0.0, 1.0, 0.0), 0.1)
    d = ctl.decide(0.1)
    assert d.driving and d.goal_index == 1 and d.goal == (1.0, 1.0)
    # Anchored at that pose, the task frame turns it to 'origin heading +y, goal at (0, 1)'.
    np.testing.assert_allclose(policy.seen[-1], [0.0, -0.5, 0.0], atol=1e-6)
    ctl.on_odom((1.03, 0.97, 0.0), 0.2)
    d = ctl.decide(0.2)
    assert not d.driving and d.reason == 'goal reached' and d.command == (0.0, 0.0)


def test_parse_waypoints_rejects_odd_lists():
    assert parse_waypoints([1, 2, 3, 4]) == [(1.0, 2.0), (3.0, 4.0)]
    with pytest.raises(ValueError, match='pairs'):
        parse_waypoints([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match='sensor_timeout'):
        ControllerConfig(sensor_timeout=0.0)


def lds01(obstacle_deg=None, distance=None):
    """Return an LDS-01-like scan (0.0 = no return) with one return at ``obstacle_deg``."""
    ranges = np.zeros(360)
    if obstacle_deg is not None:
        ranges[int(round(obstacle_deg)) % 360] = distance
    return Scan(ranges, 0.0, math.radians(1.0), 0.12, 3.5)


@pytest.mark.parametrize('task', ['waypoint', 'obstacle'])
def test_forward_motion_is_refused_near_an_obstacle_ahead(task):
    ctl, policy = make(task, stop_distance=0.18, stop_half_angle=30.0)
    ctl.set_goals([(0.0, 1.0)])
    ctl.on_odom(START, 0.0)
    ctl.on_scan(lds01(), 0.0)
    assert ctl.decide(0.0).command == (0.22, -2.84)  # nothing in range: drive
    ctl.on_scan(lds01(-25.0, 0.15), 0.1)
    d = ctl.decide(0.1)
    assert d.driving and d.reason == 'obstacle ahead' and d.command == (0.0, -2.84)
    ctl.on_scan(lds01(45.0, 0.15), 0.2)  # beside, not ahead
    assert ctl.decide(0.2).command == (0.22, -2.84)
    ctl.on_scan(lds01(0.0, 0.10), 0.3)  # below range_min: no return, not an obstacle
    assert ctl.decide(0.3).command == (0.22, -2.84)
    ctl.on_scan(lds01(0.0, 0.17), 0.4)
    policy.cmd = (-0.1, 0.5)  # reversing away stays allowed
    assert ctl.decide(0.4).command == (-0.1, 0.5)
    policy.cmd = (0.22, 0.0)  # straight on: nothing is left of it, so it is a stop
    d = ctl.decide(0.45)
    assert not d.driving and d.reason == 'obstacle ahead' and d.command == (0.0, 0.0)
    off, _ = make(task, stop_distance=0.0)
    off.set_goals([(0.0, 1.0)])
    off.on_odom(START, 0.0)
    off.on_scan(lds01(0.0, 0.15), 0.0)
    assert off.decide(0.0).reason == 'tracking'


def test_the_waypoint_task_drives_without_a_scan_but_stops_when_its_scan_goes_stale():
    ctl, _ = make('waypoint', sensor_timeout=0.5)
    ctl.set_goals([(0.0, 1.0)])
    ctl.on_odom(START, 0.0)
    assert ctl.decide(0.0).driving  # no lidar at all: the front stop is simply off
    ctl.on_scan(lds01(), 0.0)
    ctl.on_odom(START, 0.6)
    assert ctl.decide(0.6).reason == 'scan stale'  # it came once: it must keep coming


def drive(ctl, pose, seconds=60.0, period=0.1):
    """Integrate unicycle kinematics under the controller; return (last decision, pose)."""
    x, y, yaw = pose
    t = 0.0
    decision = None
    while t < seconds:
        ctl.on_odom((x, y, yaw), t)
        decision = ctl.decide(t)
        if not decision.driving:
            break
        v, w = decision.command
        x += v * math.cos(yaw) * period
        y += v * math.sin(yaw) * period
        yaw += w * period
        t += period
    return decision, (x, y, yaw)


@pytest.mark.parametrize('heading', [0.0, math.pi / 2, math.pi, -2.5])
@pytest.mark.parametrize('x0, y0', [(0.0, 0.0), (1.5, -2.0)])
def test_odom_frame_goals_are_reached_from_any_start_heading(heading, x0, y0):
    """The same goals relative to the robot (1 m ahead, then 0.6 m left of 1.5 m ahead)."""
    policy = NumpyPolicy.load(str(pretrained('waypoint_logo.npz')))
    ctl = PolicyController(load_task('waypoint'), ControllerConfig(), policy)
    c, s = math.cos(heading), math.sin(heading)
    relative = [(1.0, 0.0), (1.5, 0.6)]
    goals = [(x0 + c * a - s * b, y0 + s * a + c * b) for a, b in relative]
    ctl.set_goals(goals)
    decision, (x, y, _) = drive(ctl, (x0, y0, heading))
    assert decision.reason == 'goal reached', decision
    assert math.hypot(x - goals[-1][0], y - goals[-1][1]) <= 0.05 * math.sqrt(2)


class Stamped:
    """A stand-in policy with a meta stamp; records whether it was asked to sample."""

    def __init__(self, stamp=None):
        self.meta = {} if stamp is None else {'action_selection': stamp}
        self.sampled = []

    def command(self, obs, rng=None):
        self.sampled.append(rng is not None)
        return np.zeros(2)


@pytest.mark.parametrize('requested, stamp, used', [
    ('auto', None, 'argmax'), ('auto', 'sample', 'sample'), ('auto', 'argmax', 'argmax'),
    ('auto', 'bogus', 'argmax'), ('argmax', 'sample', 'argmax'), ('sample', None, 'sample')])
def test_auto_action_selection_follows_the_policys_stamp(requested, stamp, used):
    policy = Stamped(stamp)
    ctl = PolicyController(load_task('waypoint'), ControllerConfig(action_selection=requested),
                           policy)
    assert ControllerConfig().action_selection == 'auto'
    assert ctl.action_selection == used
    ctl.on_odom(START, 0.0)
    ctl.set_goals([(0.0, 1.0)])
    assert ctl.decide(0.1).driving
    assert policy.sampled == [used == 'sample']
    with pytest.raises(ValueError, match="'auto', 'argmax' or 'sample'"):
        ControllerConfig(action_selection='mean')


def test_shipping_stamps_the_selection_its_evaluations_favour(tmp_path):
    assert choose_action_selection({'success_rate': 0.5, 'collision_rate': 0.0},
                                   {'success_rate': 0.98, 'collision_rate': 0.0}) == 'sample'
    assert choose_action_selection({'success_rate': 0.95, 'collision_rate': 0.0},
                                   {'success_rate': 0.95, 'collision_rate': 0.0}) == 'argmax'
    assert choose_action_selection({'success_rate': 0.5, 'collision_rate': 0.1},
                                   {'success_rate': 0.9, 'collision_rate': 0.2}) == 'argmax'
    stem = str(tmp_path / 'wp')
    paths = ship_policy(str(pretrained('waypoint_logo.pt')), stem, 'waypoint',
                        action_selection='sample')
    shipped = NumpyPolicy.load(paths[0])
    assert shipped.meta['action_selection'] == 'sample'
    ctl = PolicyController(load_task('waypoint'), ControllerConfig(), shipped)
    assert ctl.action_selection == 'sample'
    assert NumpyPolicy.load(paths[1]).meta['action_selection'] == 'sample'
