"""Goal-less teleop bags (``ros2 bag record /odom /scan /cmd_vel``) become hindsight segments.

The bags are written the way Jazzy's ``ros2 bag record`` writes them (rosbags Writer,
metadata v9 with the offered QoS as a list, MCAP and sqlite3, wall-clock receive times),
holding a scripted drive (teleop_drive.py): several goals in a row, pauses, one odom gap,
TwistStamped commands at the teleop's own rate and clock. Pure: no ROS graph.
"""
import importlib.util
import json
import math
from pathlib import Path
import shutil
import subprocess
import sys

from demo_recorder.bagio import BagWriter, make_qos
from demo_recorder.hindsight import (
    DROP_REASONS, hindsight_segments, HindsightRules, load_hindsight_dataset,
    load_task_parameters, segment_drive, TaskParameters,
)
from demo_recorder.reader import (
    action_distances, BagError, iter_odom_samples, OdomSample, TopicNames,
)
import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location('demo_teleop_drive', HERE / 'teleop_drive.py')
teleop = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(teleop)

#: Five goals in a row from (0, 0) facing +x: A 1.04 m ahead; B 1.27 m (one segment, within
#: sqrt(2)); C 1.70 m after a 90 degree turn (cut into two halves); D 1.56 m with an odom
#: gap halfway (two segments); E 1.21 m.
GOALS = [(1.0, 0.3), (1.9, 1.2), (0.7, 2.4), (-0.5, 1.4), (0.0, 0.3)]
WAYPOINT = load_task_parameters('waypoint')


def waypoint_rules(**overrides) -> HindsightRules:
    return HindsightRules.for_task(WAYPOINT, **overrides)


@pytest.fixture(scope='module')
def drive():
    """Return the scripted drive, with a 1 s odom gap when the robot is halfway from C to D."""
    plain = teleop.scripted_drive(GOALS)
    middle = (np.array(GOALS[2]) + np.array(GOALS[3])) / 2.0
    trace = plain.trace
    t_gap = float(trace[np.argmin(np.hypot(trace[:, 1] - middle[0],
                                           trace[:, 2] - middle[1])), 0])
    return teleop.scripted_drive(GOALS, gap=(t_gap, t_gap + 1.0))


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_teleop_drive_splits_at_stops_and_gaps_with_goals_where_it_stopped(
        tmp_path, drive, storage):
    bag = teleop.write_record_bag(tmp_path / 'rosbag2_2026_12_15-08_00_00', drive.events,
                                  storage)
    report = hindsight_segments(bag, waypoint_rules(), action_table=WAYPOINT.action_table)
    ends = [seg.end for seg in report.segments]
    assert ends == ['stop', 'stop', 'cut: reach', 'stop', 'gap', 'stop', 'stop'], ends
    assert report.drives == 2  # the gap
    stops = [seg.goal[:2] for seg in report.segments if seg.end == 'stop']
    np.testing.assert_allclose(stops, GOALS, atol=0.05)
    for seg in report.segments:  # task-shaped: within sqrt(2) m and 20 s, >= 0.5 m
        assert 0.5 <= seg.distance <= math.sqrt(2) + 0.03 and seg.seconds <= 20.0
        assert len(seg.samples) >= 10
        times = np.array([s.time for s in seg.samples])
        assert np.all(np.diff(times) >= 0.075)  # one sample per control period
    # B to C is cut where the robot is 1 m to the left of where it stood at B, as far as
    # the task's waypoint line lies from its start (the shipped tasks: x_w ~ U[-1, 1] beside
    # a robot facing +x, y_w = 1)
    first = report.segments[2]
    assert first.goal_ahead[1] == pytest.approx(1.0, abs=0.03)
    assert abs(first.goal_ahead[0]) < 0.2
    # every odom message is kept or dropped with one reason
    assert report.samples + sum(report.dropped.values()) == drive.odom_count
    assert set(report.dropped) == set(DROP_REASONS)
    assert report.dropped['stopped'] >= 5 * 20  # five 2 s pauses + the idle start at 20 Hz
    assert report.far_commands == 0 and report.action_counts.sum() == report.samples


def test_each_odom_pairs_with_the_latest_command_received_before_it(tmp_path):
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    events = []
    for i in range(40):  # odom at 20 Hz on the robot's clock
        msg = Odometry()
        msg.header.stamp.sec = 7000 + i // 20
        msg.pose.pose.position.x = 0.01 * i
        msg.pose.pose.orientation.w = 1.0
        events.append((0.05 * i, '/odom', msg))
    for k, t in enumerate([0.02, 0.33, 0.71, 1.99]):  # a teleop at its own (irregular) rate,
        msg = TwistStamped()                         # stamped with its own (wall) clock
        msg.header.stamp.sec = 1_781_500_000 + k
        msg.twist.linear.x = 0.1 * (k + 1)
        events.append((t, '/cmd_vel', msg))
    bag = teleop.write_record_bag(tmp_path / 'bag', sorted(events, key=lambda e: e[0]))
    samples = list(iter_odom_samples(bag))
    assert len(samples) == 40 and samples[0].command is None
    by_time = {round(s.time - teleop.WALL_T0, 2): s for s in samples}
    assert by_time[0.3].command[0] == pytest.approx(0.1)
    assert by_time[0.35].command[0] == pytest.approx(0.2)
    assert by_time[0.35].command_age == pytest.approx(0.02, abs=1e-6)
    assert by_time[1.95].command[0] == pytest.approx(0.3)
    assert by_time[1.95].command_age == pytest.approx(1.24, abs=1e-6)
    report = segment_drive(samples, waypoint_rules(min_distance=0.1, min_samples=1,
                                                   sample_period=0.0))
    assert report.dropped['no command yet'] == 1
    # 0.71 s + 0.5 s: the odoms from 1.25 s to 1.90 s carry a stale command (the last one,
    # at 1.95 s, is the drive's end: its goal)
    assert report.dropped['command stale'] == 14


def _line(x0: float, count: int, t0: float = 0.0, yaw: float = 0.0, command=(0.2, 0.0)):
    return [OdomSample(time=t0 + 0.05 * i, pose=np.array([x0 + 0.01 * i, 0.0, yaw]),
                       twist=np.array(command), command=np.array(command), command_age=0.01)
            for i in range(count)]


def test_a_pose_jump_splits_the_drive():
    # 1.2 m along x, then odometry resets to the origin and the robot drives 0.8 m again
    odoms = _line(0.0, 121) + _line(0.0, 81, t0=6.05)
    report = segment_drive(odoms, waypoint_rules())
    assert report.drives == 2
    assert [seg.end for seg in report.segments] == ['jump', 'end of bag']
    np.testing.assert_allclose(report.segments[0].goal[:2], [1.2, 0.0], atol=1e-9)
    assert report.samples + sum(report.dropped.values()) == len(odoms)


def test_long_drives_are_cut_into_task_sized_pieces():
    # 3.3 m to the left of the start (odom +x, the robot facing -y): cut at 1 m, 1 m, then
    # 1.3 m (the 0.3 m tail joins the piece before it: still within sqrt(2) m)
    report = segment_drive(_line(0.0, 331, yaw=-math.pi / 2), waypoint_rules())
    assert [seg.end for seg in report.segments] == ['cut: reach', 'cut: reach', 'end of bag']
    np.testing.assert_allclose([s.distance for s in report.segments], [1.0, 1.0, 1.3],
                               atol=0.011)
    # 3.3 m straight ahead, where no waypoint of the task lies: cut at the farthest waypoint's
    # distance, sqrt(2) m, twice; the 0.47 m tail cannot join (1.89 m), so the last two
    # pieces split into halves
    report = segment_drive(_line(0.0, 331), waypoint_rules())
    assert [seg.end for seg in report.segments] == ['cut: distance', 'cut: halves', 'end of bag']
    np.testing.assert_allclose([s.distance for s in report.segments], [1.42, 0.94, 0.94],
                               atol=0.011)
    # A task whose waypoints lie ahead (reach_bearing 0) cuts the straight drive at 1 m
    report = segment_drive(_line(0.0, 331), waypoint_rules(reach_bearing=0.0))
    assert [seg.end for seg in report.segments] == ['cut: reach', 'cut: reach', 'end of bag']
    # a drive of 60 s at 0.02 m/s: cut by time (20 s), not by distance
    slow = [OdomSample(time=0.05 * i, pose=np.array([0.001 * i, 0.0, 0.0]),
                       twist=np.zeros(2), command=np.array([0.02, 0.0]), command_age=0.01)
            for i in range(1201)]
    report = segment_drive(slow, waypoint_rules(still_distance=0.0005, min_distance=0.3))
    assert [s.end for s in report.segments] == ['cut: time', 'cut: time', 'end of bag']
    assert all(abs(s.seconds - 20.0) < 0.06 for s in report.segments)


def test_short_segments_are_dropped_and_counted():
    odoms = _line(0.0, 30)  # 0.29 m: shorter than half the task's nearest waypoint
    report = segment_drive(odoms, waypoint_rules())
    assert report.segments == []
    assert report.dropped['segment too short'] == 29 and report.dropped['at the goal'] == 1


def test_commands_map_to_the_nearest_action_in_grid_steps_and_far_ones_are_counted():
    table = WAYPOINT.action_table
    index, distance = action_distances(
        [[0.2, 0.0], [0.05, 1.2], [0.0, 2.84], [-0.15, 0.0], [0.3, 0.0]], table)
    assert index.tolist() == [12, 4, 4, 2, 12]
    # steps are 0.11 m/s and 0.75 rad/s; far = more than one step from every row
    np.testing.assert_allclose(distance, [0.02 / 0.11, math.hypot(0.05 / 0.11, 0.3 / 0.75),
                                          1.34 / 0.75, 0.15 / 0.11, 0.08 / 0.11])
    odoms = _line(0.0, 61, command=(0.0, 2.84))[:30] + _line(0.29, 31, t0=1.5)
    report = segment_drive(odoms, waypoint_rules(), table)
    # 30 of the 60 odoms (one per control period), less 2 within 5 cm of the goal; the 15
    # turning at 2.84 rad/s are far (1.8 steps beyond the table's 1.5 rad/s)
    assert report.samples == 28 and report.far_commands == 15


def test_inspect_shows_what_training_would_extract(tmp_path, drive):
    bag = teleop.write_record_bag(tmp_path / 'bag', drive.events)
    result = subprocess.run([sys.executable, '-m', 'demo_recorder.inspect_cli', str(bag),
                             '--task', 'waypoint', '--json'], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    extract = json.loads(result.stdout)['hindsight']
    assert len(extract['segments']) == 7 and extract['drives'] == 2
    assert extract['dropped']['stopped'] >= 100 and extract['far_commands'] == 0
    assert sum(r['count'] for r in extract['action_histogram']) == extract['samples']
    text = subprocess.run([sys.executable, '-m', 'demo_recorder.inspect_cli', str(bag),
                           '--task', 'waypoint'], capture_output=True, text=True, timeout=60)
    assert text.returncode == 0 and 'cut: reach' in text.stdout and 'stopped' in text.stdout
    bad = subprocess.run([sys.executable, '-m', 'demo_recorder.inspect_cli', str(bag),
                          '--task', 'nosuchtask'], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 1 and len(bad.stderr.strip().splitlines()) == 1
    assert 'nosuchtask.yaml' in bad.stderr and 'Traceback' not in bad.stderr


def test_namespaced_teleop_bags_are_found(tmp_path):
    run = teleop.scripted_drive(GOALS[:2], topic_prefix='/robot3/')
    bag = teleop.write_record_bag(tmp_path / 'bag', run.events)
    from demo_recorder.reader import detect_namespace
    topics = TopicNames(namespace=detect_namespace(bag))
    report = hindsight_segments(bag, waypoint_rules(), topics)
    assert len(report.segments) == 2


# ----------------------------------------------------------------- bags of the wrong shape

def _wrong_bag(kind: str, tmp_path: Path) -> Path:
    drive = teleop.scripted_drive(GOALS[:1])
    if kind == 'no odom':
        events = [e for e in drive.events if not e[1].endswith('odom')]
    elif kind == 'no cmd_vel':
        events = [e for e in drive.events if not e[1].endswith('cmd_vel')]
    elif kind == 'empty':
        writer = BagWriter(tmp_path / 'bag')
        writer.add_topic('/odom', 'nav_msgs/msg/Odometry', [make_qos()])
        writer.add_topic('/cmd_vel', 'geometry_msgs/msg/TwistStamped', [make_qos()])
        writer.close()
        return tmp_path / 'bag'
    else:
        raise AssertionError(kind)
    return teleop.write_record_bag(tmp_path / 'bag', events)


WRONG = {
    'no odom': 'no topic /odom (odom: nav_msgs/msg/Odometry) in the bag; topics: /cmd_vel;',
    'no cmd_vel': 'no topic /cmd_vel (cmd_vel: geometry_msgs/msg/Twist or '
                  'geometry_msgs/msg/TwistStamped) in the bag; topics: /odom;',
    'empty': 'no odom messages',
}


@pytest.mark.parametrize('kind', sorted(WRONG))
def test_bags_of_the_wrong_shape_give_one_line(tmp_path, kind):
    bag = _wrong_bag(kind, tmp_path)
    with pytest.raises(BagError) as info:
        load_hindsight_dataset(bag, lambda s: s.pose, waypoint_rules())
    message = str(info.value)
    assert '\n' not in message and message.startswith(str(bag)) and WRONG[kind] in message
    result = subprocess.run([sys.executable, '-m', 'demo_recorder.inspect_cli', str(bag),
                             '--task', 'waypoint'], capture_output=True, text=True, timeout=60)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 1 and len(lines) == 1 and WRONG[kind] in lines[0]


def test_a_scan_task_needs_scans(tmp_path, drive):
    bag = teleop.write_record_bag(tmp_path / 'bag', drive.events)
    obstacle = load_task_parameters('obstacle')
    with pytest.raises(BagError, match=r'no topic /scan \(scan: sensor_msgs/msg/LaserScan\)'):
        hindsight_segments(bag, HindsightRules.for_task(obstacle))


def test_task_parameters_come_from_the_task_yaml():
    assert WAYPOINT.action_table.shape == (15, 2) and not WAYPOINT.uses_lidar
    assert WAYPOINT.nearest_waypoint == 1.0
    assert WAYPOINT.farthest_waypoint == pytest.approx(math.sqrt(2))
    assert WAYPOINT.waypoint_bearing == pytest.approx(math.pi / 2)   # to the robot's left
    assert WAYPOINT.waypoint_reach == pytest.approx(1.0)
    rules = waypoint_rules()
    assert (rules.max_seconds, rules.sample_period, rules.min_samples) == (20.0, 0.1, 10)
    assert load_task_parameters('obstacle').uses_lidar
    narrow = TaskParameters('w', ((0.1, 0.0),), waypoint_x_range=(0.5, 1.0), waypoint_y=1.0)
    assert narrow.nearest_waypoint == pytest.approx(math.hypot(0.5, 1.0))


# ------------------------------------------------------- ROS 2's own rosbag2 test resources

MIRROR = Path('/work/.mirror')


def _rosbag2_git_dir():
    for candidate in sorted(MIRROR.glob('ros2+rosbag2*')):
        for git_dir in (candidate / 'repo', candidate):
            if (git_dir / 'HEAD').exists() and (git_dir / 'objects').is_dir():
                return git_dir
    return None


def _upstream_bags(git_dir: Path, out: Path):
    """Extract rosbag2's small test bags (from its HEAD) into ``out``: [(name, path)].

    A directory holding a metadata.yaml or split storage files is one bag; storage files
    lying loose next to unrelated files (rosbag2_cpp's test bags) are one bag each.
    """
    listing = subprocess.run(['git', '--git-dir', str(git_dir), 'ls-tree', '-r', '-l',
                              'HEAD'], capture_output=True, text=True, check=True).stdout
    files = []
    for line in listing.splitlines():
        meta, name = line.split('\t', 1)
        size = meta.split()[3]
        in_tests = '/test/' in name or name.startswith('rosbag2_tests/resources/')
        small = size.isdigit() and int(size) < 10**6
        if in_tests and small and name.endswith(('.mcap', '.db3', '/metadata.yaml')):
            files.append(name)
    by_dir = {}
    for name in files:
        by_dir.setdefault(str(Path(name).parent), []).append(name)
    bags = []
    for directory, members in sorted(by_dir.items()):
        is_dir_bag = any(m.endswith('metadata.yaml') for m in members) or directory.endswith(
            'multiple_files')
        groups = [(directory, members)] if is_dir_bag else [(m, [m]) for m in members]
        for key, group in groups:
            target = out / key.replace('/', '__')
            for member in group:
                data = subprocess.run(['git', '--git-dir', str(git_dir), 'show',
                                       f'HEAD:{member}'], capture_output=True,
                                      check=True).stdout
                path = target / Path(member).name if is_dir_bag else target
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(data)
            bags.append((key, target))
    return bags


def test_rosbag2s_own_test_bags_read_or_name_what_is_missing(tmp_path):
    git_dir = _rosbag2_git_dir()
    if git_dir is None or shutil.which('git') is None:
        pytest.skip('no ros2/rosbag2 snapshot under /work/.mirror (fetch github:ros2/rosbag2 '
                    'to run this test)')
    bags = _upstream_bags(git_dir, tmp_path)
    assert len(bags) >= 20, [name for name, _ in bags]
    outcomes = {}
    for name, path in bags:
        try:
            dataset, _ = load_hindsight_dataset(path, lambda s: s.pose, waypoint_rules())
        except BagError as exc:
            message = str(exc)
            assert '\n' not in message and message.startswith(str(path)), (name, message)
            outcomes[name] = message[len(str(path)) + 2:]
        else:  # none of rosbag2's test bags holds odometry (upstream notes, section 5.1)
            raise AssertionError(f'{name}: read as a drive of {len(dataset)} samples')
    missing_odom = [n for n, m in outcomes.items() if m.startswith(
        'no topic /odom (odom: nav_msgs/msg/Odometry) in the bag; topics: ')]
    # every bag rosbags can open names the missing topic and lists the bag's topics
    assert len(missing_odom) >= 15, outcomes
    for name, message in outcomes.items():
        assert (name in missing_odom and message.split('topics: ')[1][:4] != 'none') or any(
            word in message for word in ('metadata.yaml is missing', 'cannot read bag',
                                         'corrupt bag')), (name, message)
    talker = [m for n, m in outcomes.items() if n.endswith('mcap/talker')]
    assert talker and '/topic' in talker[0] and '/rosout' in talker[0]


@pytest.mark.parametrize('yaw, dropped', [(0.0, True), (math.pi / 4, False)])
def test_samples_inside_the_tasks_success_square_are_dropped_as_at_the_goal(yaw, dropped):
    # A diagonal drive to (0.8, 0.8). The sample at (0.76, 0.76) is 0.057 m from the goal:
    # outside a 0.05 m circle, inside the task's 0.05 m square when the episode's frame (the
    # start pose's) is axis-aligned with the offset; 0.057 m ahead when it is turned 45 deg.
    odoms = [OdomSample(time=0.05 * i, pose=np.array([0.01 * i, 0.01 * i, yaw]),
                        twist=np.array([0.2, 0.0]), command=np.array([0.2, 0.0]),
                        command_age=0.01) for i in range(81)]
    report = segment_drive(odoms, waypoint_rules())
    assert len(report.segments) == 1
    kept = {round(float(s.pose[0]), 4) for s in report.segments[0].samples}
    assert (0.76 not in kept) == dropped
    assert 0.74 in kept  # 0.06 m off on both axes: outside the square either way
