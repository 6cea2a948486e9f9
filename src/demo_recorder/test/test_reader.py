"""Pure tests of the bag reader, writer and repair (no ROS graph)."""
import json
import math
from pathlib import Path
import subprocess
import sys

from demo_recorder.bagio import BagWriter, make_qos, repair_bag
from demo_recorder.reader import (BagError, iter_aligned_samples, load_dataset,
                                  load_demonstrations, nearest_action, TopicNames)
import numpy as np
import pytest
import yaml


def _odom(x, y, yaw, v=0.0, w=0.0, stamp=None):
    from nav_msgs.msg import Odometry
    msg = Odometry()
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(
        yaw / 2)
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(v), float(w)
    if stamp is not None:
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(stamp), int(round(
            (stamp % 1) * 1e9))
    return msg


def _twist(v, w):
    from geometry_msgs.msg import Twist
    msg = Twist()
    msg.linear.x, msg.angular.z = float(v), float(w)
    return msg


def _twist_stamped(v, w, stamp):
    from geometry_msgs.msg import TwistStamped
    msg = TwistStamped()
    msg.twist = _twist(v, w)
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(stamp), int(round((stamp % 1) * 1e9))
    return msg


def _goal(x, y, yaw=0.0):
    from geometry_msgs.msg import PoseStamped
    msg = PoseStamped()
    msg.pose.position.x, msg.pose.position.y = x, y
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return msg


def _scan(value):
    from sensor_msgs.msg import LaserScan
    msg = LaserScan()
    msg.ranges = [value] * 359 + [float('inf')]
    return msg


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_each_command_pairs_with_latest_state_received_before_it(tmp_path, helpers, storage):
    bag = helpers.write_bag(tmp_path / 'bag', [
        (0.00, '/cmd_vel', _twist(9.0, 9.0)),  # before any odom: skipped
        (0.01, '/odom', _odom(1.0, 2.0, 0.5, v=0.1, w=0.2)),
        (0.05, '/cmd_vel', _twist(0.1, -1.0)),
        (0.06, '/scan', _scan(1.5)),
        (0.10, '/odom', _odom(1.1, 2.1, -0.5)),
        (0.12, '/cmd_vel', _twist(0.2, 1.0)),
        (0.13, '/goal_pose', _goal(0.5, 1.0, 1.0)),
        (0.15, '/cmd_vel', _twist(0.0, 0.0)),
    ], storage=storage)
    samples = list(iter_aligned_samples(bag))
    assert [tuple(s.command) for s in samples] == [(0.1, -1.0), (0.2, 1.0), (0.0, 0.0)]
    np.testing.assert_allclose(samples[0].pose, [1.0, 2.0, 0.5])
    np.testing.assert_allclose(samples[0].twist, [0.1, 0.2])
    assert samples[0].scan is None and samples[0].goal is None
    np.testing.assert_allclose(samples[1].pose, [1.1, 2.1, -0.5])
    assert samples[1].scan.shape == (360,) and samples[1].scan[0] == np.float32(1.5)
    assert np.isinf(samples[1].scan[-1])
    np.testing.assert_allclose(samples[2].goal, [0.5, 1.0, 1.0])
    assert samples[2].time == pytest.approx(0.15)


def test_twist_stamped_and_header_alignment(tmp_path, helpers):
    # The command answers the odom stamped 2.0 but arrives after the odom stamped 2.1.
    bag = helpers.write_bag(tmp_path / 'bag', [
        (10.00, '/odom', _odom(0.0, 0.0, 0.0, stamp=2.0)),
        (10.09, '/odom', _odom(0.5, 0.0, 0.0, stamp=2.1)),
        (10.10, '/cmd_vel', _twist_stamped(0.22, 0.5, stamp=2.0)),
        # ... and this one was received before the odom it answers
        (10.19, '/cmd_vel', _twist_stamped(0.11, 0.0, stamp=2.2)),
        (10.20, '/odom', _odom(0.7, 0.0, 0.0, stamp=2.2)),
    ])
    by_receive = list(iter_aligned_samples(bag))
    by_header = list(iter_aligned_samples(bag, alignment='header'))
    assert [s.pose[0] for s in by_receive] == [0.5, 0.5]
    assert [s.pose[0] for s in by_header] == [0.0, 0.7]
    np.testing.assert_allclose(by_header[0].command, [0.22, 0.5])
    assert by_header[0].time == pytest.approx(2.0)
    plain = helpers.write_bag(tmp_path / 'plain', [(1.0, '/odom', _odom(0, 0, 0)),
                                                   (1.1, '/cmd_vel', _twist(0.1, 0.0))])
    with pytest.raises(BagError, match='needs TwistStamped'):
        list(iter_aligned_samples(plain, alignment='header'))


def test_load_dataset_maps_to_action_table_projects_and_numbers_episodes(tmp_path, helpers):
    table = helpers.ACTION_TABLE
    rng = np.random.default_rng(0)
    bags = []
    for b in range(2):
        events = [(0.0, '/odom', _odom(0.0, 0.0, math.pi / 2))]
        chosen = []
        t = 0.01
        for goal_index in range(2):
            events.append((t + 0.015, '/goal_pose', _goal(0.3 * goal_index - 0.2 * b, 1.0)))
            for _ in range(5):
                t += 0.1
                row = int(rng.integers(len(table)))
                chosen.append(row)
                v, w = table[row] + rng.uniform(-0.01, 0.01, size=2)  # noisy teleop
                events.append((t, '/odom', _odom(0.01 * t, 0.1 * t, math.pi / 2)))
                events.append((t + 0.01, '/cmd_vel', _twist(float(v), float(w))))
        bags.append((helpers.write_bag(tmp_path / f'bag{b}', events), chosen))
    data = load_dataset([p for p, _ in bags], helpers.waypoint_observation, table,
                        projection=[0, 2])
    assert data.observations.shape == (20, 2) and data.observations.dtype == np.float32
    assert data.actions.dtype == np.int64
    assert data.actions.tolist() == bags[0][1] + bags[1][1]
    assert data.episode_ids.tolist() == [0] * 5 + [1] * 5 + [2] * 5 + [3] * 5
    full = load_dataset(bags[0][0], helpers.waypoint_observation)
    assert full.actions.shape == (10, 2) and full.observations.shape == (10, 3)
    np.testing.assert_allclose(full.observations[:, [0, 2]], data.observations[:10], rtol=1e-6)
    obs, actions = load_demonstrations(tmp_path, helpers.waypoint_observation, table)
    assert obs.shape == (20, 3) and actions.tolist() == data.actions.tolist()


def test_episodes_split_on_resets_and_gaps(tmp_path, helpers):
    events = []
    for i, (t, x) in enumerate([(0.0, 0.0), (0.1, 0.02), (0.2, 0.04),  # drive
                                (0.3, 0.0), (0.4, 0.02),               # reset: x jumps back
                                (2.0, 0.04), (2.1, 0.06)]):            # 1.6 s pause
        events += [(t, '/odom', _odom(x, 0.0, 0.0)), (t + 0.01, '/cmd_vel', _twist(0.2, i))]
    bag = helpers.write_bag(tmp_path / 'bag', events)
    assert [s.episode for s in iter_aligned_samples(bag)] == [0] * 7
    assert [s.episode for s in iter_aligned_samples(bag, episode_jump=0.03)] == [
        0, 0, 0, 1, 1, 1, 1]
    assert [s.episode for s in iter_aligned_samples(bag, episode_jump=0.03,
                                                    episode_gap=1.0)] == [0, 0, 0, 1, 1, 2, 2]


def test_nearest_action_recovers_rows_under_noise(helpers):
    table = helpers.ACTION_TABLE
    assert nearest_action(table, table).tolist() == list(range(15))
    noisy = table + np.array([0.04, 0.4])  # under half a grid step in both columns
    assert nearest_action(noisy, table).tolist() == list(range(15))


def test_writer_metadata_is_version_9_with_offered_qos(tmp_path):
    from rclpy.serialization import serialize_message
    for storage in ('mcap', 'sqlite3'):
        writer = BagWriter(tmp_path / storage, storage=storage)
        writer.add_topic('/scan', 'sensor_msgs/msg/LaserScan',
                         [make_qos('best_effort', 'volatile', 5)])
        writer.write('/scan', 1, serialize_message(_scan(1.0)))
        writer.close()
        meta = yaml.safe_load((tmp_path / storage / 'metadata.yaml').read_text())
        info = meta['rosbag2_bagfile_information']
        assert info['version'] == 9 and info['storage_identifier'] == storage
        topic = info['topics_with_message_count'][0]['topic_metadata']
        assert topic['offered_qos_profiles'][0]['reliability'] == 'best_effort'
        assert topic['offered_qos_profiles'][0]['depth'] == 5
        assert topic['type_description_hash'].startswith('RIHS01_')


def test_mcap_library_lists_the_same_messages(tmp_path, helpers):
    from mcap.reader import make_reader
    events = [(0.1 * i, '/odom' if i % 2 else '/cmd_vel',
               _odom(i, 0, 0) if i % 2 else _twist(0.1, i)) for i in range(20)]
    bag = helpers.write_bag(tmp_path / 'bag', events)
    ours = [(topic, stamp, raw) for topic, items in helpers.raw_messages(bag).items()
            for stamp, raw, _ in items]
    with open(bag / 'bag.mcap', 'rb') as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == 'ros2'
        theirs = [(channel.topic, message.log_time, bytes(message.data))
                  for schema, channel, message in reader.iter_messages()]
        schemas = {s.name: s.encoding for s in reader.get_summary().schemas.values()}
    assert sorted(theirs) == sorted(ours) and len(theirs) == 20
    assert schemas == {'nav_msgs/msg/Odometry': 'ros2msg', 'geometry_msgs/msg/Twist': 'ros2msg'}


# ----------------------------------------------------- bags in the layout ros2 bag writes

INFINITE = {'sec': 9223372036, 'nsec': 854775807}


def _qos_v9(reliability, durability):
    return {'history': 'unknown', 'depth': 0, 'reliability': reliability,
            'durability': durability, 'deadline': INFINITE, 'lifespan': INFINITE,
            'liveliness': 'automatic', 'liveliness_lease_duration': INFINITE,
            'avoid_ros_namespace_conventions': False}


def _qos_v8(reliability, durability):
    codes = {'reliable': 1, 'best_effort': 2, 'volatile': 2, 'transient_local': 1}
    return yaml.safe_dump([dict(_qos_v9(reliability, durability), history=3,
                                reliability=codes[reliability],
                                durability=codes[durability], liveliness=1)],
                          sort_keys=False).strip()


def _ros2_bag_record_fixture(path: Path, version: int, storage: str, events) -> Path:
    """Write a bag laid out like Jazzy's (v9) or Iron's (v8) ``ros2 bag record`` output.

    MCAP storage is written by the ``mcap`` library (libmcap's layout: zstd chunks,
    channel metadata offered_qos_profiles + topic_type_hash, a rosbag2 metadata record);
    sqlite3 by rosbags' Writer (the same schema as rosbag2_storage_sqlite3), renamed.
    metadata.yaml carries the fields and names rosbag2 writes for that version.
    """
    from rclpy.serialization import serialize_message
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    qos = {'/odom': ('best_effort', 'volatile'), '/scan': ('best_effort', 'volatile'),
           '/cmd_vel': ('reliable', 'volatile'), '/goal_pose': ('reliable', 'transient_local')}
    topics = {}
    for _, topic, msg in events:
        topics.setdefault(topic, msg_type(msg))
    name = f'rosbag2_2026_12_14-01_00_00_0.{"mcap" if storage == "mcap" else "db3"}'
    path.mkdir()
    counts = dict.fromkeys(topics, 0)
    if storage == 'mcap':
        from mcap.writer import CompressionType, Writer
        with open(path / name, 'wb') as stream:
            writer = Writer(stream, compression=CompressionType.ZSTD)
            writer.start(profile='ros2', library='libmcap 1.4.1')
            writer.add_metadata('rosbag2', {'ROS_DISTRO': 'jazzy' if version == 9 else 'iron'})
            channels = {}
            for topic, msgtype in topics.items():
                schema = writer.register_schema(msgtype, 'ros2msg', store.generate_msgdef(
                    msgtype, ros_version=2)[0].encode())
                profile = (yaml.safe_dump([_qos_v9(*qos[topic])], sort_keys=False)
                           if version == 9 else _qos_v8(*qos[topic]))
                channels[topic] = writer.register_channel(
                    topic, 'cdr', schema, {'offered_qos_profiles': profile,
                                           'topic_type_hash': store.hash_rihs01(msgtype)})
            for seq, (t, topic, msg) in enumerate(events):
                stamp = int(round(t * 1e9))
                writer.add_message(channels[topic], stamp, serialize_message(msg), stamp, seq)
                counts[topic] += 1
            writer.finish()
    else:
        tmp = path.with_name(path.name + '.tmp')
        from rosbags.rosbag2 import StoragePlugin, Writer
        with Writer(tmp, version=version, storage_plugin=StoragePlugin.SQLITE3) as writer:
            from rosbags.rosbag2.metadata import parse_qos
            conns = {t: writer.add_connection(t, m, typestore=store,
                                              offered_qos_profiles=parse_qos([_qos_v9(*qos[t])]))
                     for t, m in topics.items()}
            for t, topic, msg in events:
                writer.write(conns[topic], int(round(t * 1e9)), serialize_message(msg))
                counts[topic] += 1
        (tmp / f'{tmp.name}.db3').rename(path / name)
        for leftover in tmp.iterdir():
            leftover.unlink()
        tmp.rmdir()
    start = int(round(events[0][0] * 1e9))
    duration = int(round(events[-1][0] * 1e9)) - start
    info = {
        'version': version, 'storage_identifier': storage,
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': len(events),
        'topics_with_message_count': [
            {'topic_metadata': {
                'name': topic, 'type': msgtype, 'serialization_format': 'cdr',
                'offered_qos_profiles': ([_qos_v9(*qos[topic])] if version == 9
                                         else _qos_v8(*qos[topic])),
                'type_description_hash': store.hash_rihs01(msgtype)},
             'message_count': counts[topic]} for topic, msgtype in topics.items()],
        'compression_format': '', 'compression_mode': '',
        'relative_file_paths': [name],
        'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': len(events)}],
        'custom_data': None, 'ros_distro': 'jazzy' if version == 9 else 'iron'}
    (path / 'metadata.yaml').write_text(yaml.safe_dump({'rosbag2_bagfile_information': info},
                                                       sort_keys=False))
    return path


def msg_type(msg) -> str:
    return {'Odometry': 'nav_msgs/msg/Odometry', 'Twist': 'geometry_msgs/msg/Twist',
            'LaserScan': 'sensor_msgs/msg/LaserScan',
            'PoseStamped': 'geometry_msgs/msg/PoseStamped'}[type(msg).__name__]


@pytest.mark.parametrize('version', [8, 9])
@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_reads_bags_in_ros2_bag_record_layout(tmp_path, helpers, version, storage):
    events = [(100.0, '/goal_pose', _goal(0.4, 1.0))]
    for i in range(12):
        t = 100.01 + 0.1 * i
        events.append((t, '/odom', _odom(0.01 * i, 0.02 * i, 0.1 * i)))
        if i % 3 == 0:
            events.append((t + 0.001, '/scan', _scan(1.0 + i)))
        events.append((t + 0.002, '/cmd_vel', _twist(*helpers.ACTION_TABLE[i])))
    bag = _ros2_bag_record_fixture(tmp_path / 'rosbag2_2026_12_14-01_00_00', version,
                                   storage, events)
    data = load_dataset(bag, helpers.waypoint_observation, helpers.ACTION_TABLE)
    assert data.actions.tolist() == list(range(12))
    samples = list(iter_aligned_samples(bag))
    np.testing.assert_allclose(samples[5].pose, [0.05, 0.10, 0.5], atol=1e-12)
    assert samples[5].scan[0] == np.float32(4.0)
    result = helpers.run_cli('demo_recorder.inspect_cli', str(bag), '--json')
    assert result.returncode == 0, result.stderr
    import json
    report = json.loads(result.stdout)
    assert report['info']['version'] == version and report['info']['storage'] == storage
    assert report['demonstration']['samples'] == 12
    qos = {t['name']: t['offered_qos'] for t in report['info']['topics']}
    assert qos['/goal_pose'][0].startswith('reliable/transient_local')
    assert qos['/scan'][0].startswith('best_effort/volatile')


# ------------------------------------------------------------------------------ bad bags


def _good_events():
    return [(0.0, '/odom', _odom(0, 0, 0)), (0.1, '/cmd_vel', _twist(0.1, 0.0))] * 1


def _bad_bag(kind: str, tmp_path: Path, helpers) -> Path:
    bag = tmp_path / kind
    if kind == 'missing_topic':
        return helpers.write_bag(bag, [(0.1, '/cmd_vel', _twist(0.1, 0.0))])
    if kind == 'wrong_type':
        return helpers.write_bag(bag, [(0.0, '/odom', _twist(0, 0)),
                                       (0.1, '/cmd_vel', _twist(0.1, 0.0))])
    if kind == 'empty':
        writer = BagWriter(bag)
        writer.close()
        return bag
    if kind.startswith('truncated'):
        storage = kind.split('_')[1]
        events = [(0.01 * i, '/odom', _odom(i, 0, 0)) for i in range(3000)]
        helpers.write_bag(bag, events + [(31.0, '/cmd_vel', _twist(0.1, 0.0))],
                          storage=storage)
        file = next(bag.glob('*.mcap' if storage == 'mcap' else '*.db3'))
        data = file.read_bytes()
        file.write_bytes(data[:len(data) // 2])
        return bag
    if kind == 'unfinalised':
        helpers.write_bag(bag, _good_events())
        (bag / 'metadata.yaml').unlink()
        return bag
    raise AssertionError(kind)


BAD = {
    'missing_topic': 'no topic /odom',
    'wrong_type': 'topic /odom has type geometry_msgs/msg/Twist',
    'empty': 'no topic /odom',
    'truncated_mcap': 'cannot read bag',
    'truncated_sqlite3': 'bag',
    'unfinalised': '--repair',
}


@pytest.mark.parametrize('kind', sorted(BAD))
def test_bad_bags_give_one_line_errors(tmp_path, helpers, kind):
    bag = _bad_bag(kind, tmp_path, helpers)
    with pytest.raises(BagError) as info:
        load_dataset(bag, helpers.waypoint_observation)
    message = str(info.value)
    assert '\n' not in message and str(bag) in message and BAD[kind] in message
    result = helpers.run_cli('demo_recorder.inspect_cli', str(bag))
    assert result.returncode == 1
    assert 'Traceback' not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('inspect: ') and BAD[kind] in lines[0]


def test_empty_bag_with_topics_says_empty(tmp_path, helpers):
    writer = BagWriter(tmp_path / 'bag')
    writer.add_topic('/odom', 'nav_msgs/msg/Odometry')
    writer.add_topic('/cmd_vel', 'geometry_msgs/msg/Twist')
    writer.close()
    with pytest.raises(BagError, match='empty bag'):
        list(iter_aligned_samples(tmp_path / 'bag'))
    with pytest.raises(BagError, match='no topic /robot1/odom'):
        list(iter_aligned_samples(tmp_path / 'bag', TopicNames(namespace='robot1')))


# -------------------------------------------------------------------------------- repair

KILLED_WRITER = r'''
import os, sys
from rclpy.serialization import serialize_message
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from demo_recorder.bagio import BagWriter
writer = BagWriter(sys.argv[1], storage=sys.argv[2])
writer.add_topic('/odom', 'nav_msgs/msg/Odometry')
writer.add_topic('/cmd_vel', 'geometry_msgs/msg/Twist')
for i in range(int(sys.argv[3]) + 50):
    if i == int(sys.argv[3]):
        writer.flush()  # everything before this survives; the 50 after it are lost
    odom = Odometry(); odom.pose.pose.position.x = float(i); odom.pose.pose.orientation.w = 1.0
    cmd = Twist(); cmd.linear.x = 0.001 * i
    writer.write('/odom', 10**9 + i * 10**8, serialize_message(odom))
    writer.write('/cmd_vel', 10**9 + i * 10**8 + 1000, serialize_message(cmd))
os._exit(0)  # no close(): what SIGKILL leaves behind
'''


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_repair_rebuilds_an_unfinalised_bag(tmp_path, helpers, storage):
    bag = tmp_path / 'killed'
    subprocess.run([sys.executable, '-c', KILLED_WRITER, str(bag), storage, '400'], check=True,
                   timeout=60)
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(BagError, match='--repair'):
        list(iter_aligned_samples(bag))
    result = helpers.run_cli('demo_recorder.inspect_cli', '--repair', str(bag))
    assert result.returncode == 0, result.stderr
    assert 'repaired' in result.stderr and 'Traceback' not in result.stderr
    assert (tmp_path / 'killed.orig').is_dir()
    samples = list(iter_aligned_samples(bag))
    assert len(samples) == 400
    assert [s.pose[0] for s in samples] == [float(i) for i in range(400)]
    np.testing.assert_allclose([s.command[0] for s in samples], 0.001 * np.arange(400))


def test_repair_of_a_truncated_mcap_keeps_whole_chunks(tmp_path, helpers):
    events = [(0.01 * i, '/odom', _odom(i, 0, 0)) for i in range(3000)]
    bag = helpers.write_bag(tmp_path / 'bag', events)
    with pytest.raises(BagError, match='complete and readable; nothing to repair'):
        repair_bag(bag)
    file = bag / 'bag.mcap'
    data = file.read_bytes()
    file.write_bytes(data[:int(len(data) * 0.7)])
    report = repair_bag(bag)
    recovered = helpers.decoded_messages(bag)['odom']
    assert 0 < report.messages == len(recovered) < 3000
    assert [m.pose.pose.position.x for m in recovered] == [float(i) for i in
                                                           range(len(recovered))]


def test_namespaced_bags_are_detected_by_reader_and_inspect(tmp_path, helpers, capsys):
    from demo_recorder.inspect_cli import main as inspect_main
    from demo_recorder.reader import detect_namespace
    bag = helpers.write_bag(tmp_path / 'ns_bag', [
        (0.01, '/robot7/odom', _odom(0.0, 0.0, 0.0)),
        (0.02, '/robot7/goal_pose', _goal(0.5, 1.0)),
        (0.05, '/robot7/cmd_vel', _twist(0.11, 0.75)),
        (0.10, '/robot7/odom', _odom(0.01, 0.0, 0.07)),
        (0.15, '/robot7/cmd_vel', _twist(0.22, 0.0)),
    ])
    assert detect_namespace(bag) == '/robot7'
    assert inspect_main([str(bag), '--json']) == 0
    summary = json.loads(capsys.readouterr().out)['demonstration']
    assert summary['samples'] == 2
    # An explicit namespace still wins: the root namespace has no odom here.
    assert inspect_main([str(bag), '--namespace', '']) == 1
    assert 'no topic /odom' in capsys.readouterr().err


def test_inspect_shows_what_training_keeps_of_each_goal_episode(tmp_path, helpers):
    """A reached episode, a stop goal (a goal at the robot's own position), a miss."""
    bag = helpers.write_bag(tmp_path / 'goals', [
        (0.00, '/odom', _odom(0.0, 0.0, 0.0)),
        (0.01, '/goal_pose', _goal(0.5, 1.0)),
        (0.05, '/cmd_vel', _twist(0.2, 0.5)),
        (0.10, '/odom', _odom(0.25, 0.5, 1.0)),
        (0.15, '/cmd_vel', _twist(0.2, 0.0)),
        (0.20, '/odom', _odom(0.48, 0.97, 1.1)),        # 2 and 3 cm off: within 5 + 2.2 cm
        (0.25, '/cmd_vel', _twist(0.1, 0.0)),
        (0.30, '/goal_pose', _goal(0.48, 0.97)),        # the stop goal
        (0.35, '/cmd_vel', _twist(0.0, 0.0)),           # zero commands: skipped
        (0.36, '/cmd_vel', _twist(0.05, 0.0)),
        (0.40, '/odom', _odom(0.0, 0.0, 0.0)),          # the reset
        (0.41, '/goal_pose', _goal(-0.5, 1.0)),
        (0.45, '/cmd_vel', _twist(0.2, -0.5)),
        (0.50, '/odom', _odom(-0.2, 0.4, 2.0)),
        (0.55, '/cmd_vel', _twist(0.2, 0.0)),
    ])
    result = helpers.run_cli('demo_recorder.inspect_cli', str(bag), '--task', 'waypoint',
                             '--json')
    assert result.returncode == 0, result.stderr
    extract = json.loads(result.stdout)['goal_episodes']
    assert [(e['outcome'], e['samples']) for e in extract['episodes']] == [
        ('reached', 3), ('starts at its goal', 1), ('not reached', 2)]
    assert extract['episodes'][0]['end_distance'] == pytest.approx(math.hypot(0.02, 0.03))
    assert extract['all'] == {'episodes': 2, 'samples': 5}
    assert extract['reached'] == {'episodes': 1, 'samples': 3}
    assert extract['dropped_stop_goals'] == {'episodes': 1, 'samples': 1}
    text = helpers.run_cli('demo_recorder.inspect_cli', str(bag), '--task', 'waypoint').stdout
    assert 'dropped (a stop goal)' in text and 'demo_episodes reached: 1 episodes, 3' in text
