"""A person's teleop bag (no goals) as LOGO's guidance: hindsight segments -> task observations.

The bags hold a scripted teleoperated drive (src/demo_recorder/test/teleop_drive.py: a
pure-pursuit "person" in a kinematic unicycle, goals in a row, pauses, TwistStamped at the
teleop's own rate and clock), written the way Jazzy's ``ros2 bag record`` writes them.
"""
import csv
import importlib.util
import math
import os
from pathlib import Path
import subprocess
import sys
from typing import Dict, List

from demo_recorder.hindsight import hindsight_segments, HindsightRules, load_task_parameters
from demo_recorder.reader import AlignedSample, TopicNames
from logo_agent.core.demos import (
    DemonstrationError, hindsight_observation, load_demonstrations, segment_anchor,
)
from logo_agent.tasks import load_task, Scan
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]
_spec = importlib.util.spec_from_file_location(
    'demo_teleop_drive', ROOT / 'src' / 'demo_recorder' / 'test' / 'teleop_drive.py')
teleop = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(teleop)

GOALS = [(1.0, 0.3), (1.9, 1.2), (0.7, 2.4), (-0.5, 1.4), (0.0, 0.3)]


@pytest.fixture(scope='module')
def teleop_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('teleop') / 'rosbag2_2026_12_15-08_00_00'
    return teleop.write_record_bag(out, teleop.scripted_drive(GOALS).events, 'mcap')


def test_each_segment_is_observed_from_its_own_start(teleop_bag):
    task = load_task('waypoint')
    report = hindsight_segments(teleop_bag, HindsightRules.for_task(
        load_task_parameters('waypoint')))
    obs, actions = load_demonstrations(str(teleop_bag), task='waypoint')
    assert obs.shape == (report.samples, 3) and len(report.segments) == 7
    first = 0
    for seg in report.segments:
        ahead, left = seg.goal_ahead
        start_obs = obs[first]
        anchor = segment_anchor(task, seg.start, seg.goal)
        if np.allclose(anchor, seg.start):  # within the task's cone: the start frame as is
            # task frame: heading +x, so the goal is at (ahead, left) from the origin
            np.testing.assert_allclose(start_obs[:2], [-ahead / 2.0, -left / 2.0], atol=0.02)
        else:  # outside: the frame puts the goal at the cone's centre, 90 degrees to the
            # left, at (0, distance); the turn still to make shows in the heading error
            np.testing.assert_allclose(start_obs[:2], [0.0, -seg.distance / 2.0], atol=0.02)
            assert abs(start_obs[2] + math.pi / 2) > math.pi / 4
        last = obs[first + len(seg.samples) - 1]
        assert math.hypot(*last[:2]) * 2.0 < 0.15  # it ends at the goal
        first += len(seg.samples)
    # the person's turns in place map to the turn-in-place rows, straight runs to 0.22 m/s
    assert {4, 12} <= set(actions.tolist())


def test_an_obstacle_task_reads_the_lds01_scans_by_their_geometry(tmp_path):
    run = teleop.scripted_drive(GOALS[:2], lidar=True)
    bag = teleop.write_record_bag(tmp_path / 'bag', run.events, 'sqlite3')
    obs, _ = load_demonstrations(str(bag), task='obstacle')
    assert obs.shape[1] == 9 and len(obs) > 50
    task = load_task('obstacle')
    report = hindsight_segments(bag, HindsightRules.for_task(load_task_parameters('obstacle')))
    sample = report.segments[0].samples[0]
    expected = task.lidar_features(Scan(np.asarray(sample.scan, np.float64),
                                        *sample.scan_geometry))
    np.testing.assert_allclose(obs[0, 3:], expected, atol=1e-5)
    # the room's walls: 1.5 to 3.5 m away; LDS-01's 0.0 (no return beyond 3.5 m) reads 3.5
    assert np.all(obs[:, 3:] <= 3.5) and np.all(obs[:, 3:] > 0.9)
    assert np.mean(obs[:, 3:] < 3.5) > 0.5


def test_a_goal_pose_in_the_bag_takes_precedence(tmp_path, monkeypatch):
    from geometry_msgs.msg import PoseStamped
    monkeypatch.setitem(teleop.QOS, 'goal_pose', ('reliable', 'transient_local', 1))
    run = teleop.scripted_drive(GOALS[:2])
    goal = PoseStamped()
    goal.header.frame_id = 'odom'
    goal.pose.position.x, goal.pose.position.y = GOALS[1]
    goal.pose.orientation.w = 1.0
    bag = teleop.write_record_bag(tmp_path / 'bag', [(0.5, '/goal_pose', goal)] + run.events)
    obs, _ = load_demonstrations(str(bag), task='waypoint')
    moving = [e for e in run.events if e[1] == '/cmd_vel' and e[0] > 0.5
              and (e[2].twist.linear.x or e[2].twist.angular.z)]
    assert len(obs) == len(moving)  # one sample per non-zero command: the goal's episode
    # observed against the goal in the odom frame, paired by receive time (the teleop's
    # stamps are on its own clock): the distance to B shrinks from 2.2 m to ~0
    distance = np.hypot(obs[:, 0], obs[:, 1]) * 2.0
    assert distance[0] == pytest.approx(math.hypot(*GOALS[1]), abs=0.05)
    assert distance[-1] < 0.1 and len(set(np.round(distance, 4))) > 0.9 * len(distance)


def test_a_bag_without_odom_is_one_line(tmp_path):
    run = teleop.scripted_drive(GOALS[:1])
    events = [e for e in run.events if e[1] != '/odom']
    bag = teleop.write_record_bag(tmp_path / 'bag', events)
    with pytest.raises(DemonstrationError) as info:
        load_demonstrations(str(bag), task='waypoint')
    assert '\n' not in str(info.value)
    assert 'no topic /odom (odom: nav_msgs/msg/Odometry) in the bag; topics: /cmd_vel' in str(
        info.value)


def test_the_anchor_puts_a_goal_outside_the_cone_at_its_centre():
    task = load_task('waypoint')
    start = np.array([1.0, 2.0, 0.3])
    inside = np.array([1.0 + math.cos(0.3 + 1.2), 2.0 + math.sin(0.3 + 1.2), 0.0])
    np.testing.assert_allclose(segment_anchor(task, start, inside), start)
    behind = np.array([0.0, 2.0, 0.0])  # bearing pi: the frame turns so it lies at +pi/2
    np.testing.assert_allclose(segment_anchor(task, start, behind), [1.0, 2.0, math.pi / 2])
    sample = AlignedSample(time=0.0, pose=start, twist=np.zeros(2), scan=None, goal=behind,
                           command=np.zeros(2), start=start)
    # the goal 1 m to the left, (0, 1), in that frame; the robot's heading 0.3 there reads
    # 0.3 - pi/2, and the waypoint's bearing is pi/2: heading error 0.3 - pi
    np.testing.assert_allclose(hindsight_observation(task, sample),
                               [0.0, -0.5, 0.3 - math.pi], atol=1e-6)


# -------------------------------------------------------------------------- learning test

def logo_start(log: Path, *args: str) -> subprocess.Popen:
    """Start ``logo ARGS`` with its output going to ``log`` (the test's runs go side by side)."""
    with open(log, 'w', encoding='utf-8') as out:
        return subprocess.Popen([sys.executable, '-m', 'logo_agent.cli', *args], stdout=out,
                                stderr=subprocess.STDOUT,
                                env=dict(os.environ, OMP_NUM_THREADS='1'))


def metrics(run: Path) -> List[Dict[str, str]]:
    """Return the rows of a run's metrics.csv."""
    with open(run / 'metrics.csv', encoding='utf-8') as stream:
        return list(csv.DictReader(stream))


def training_success(rows: List[Dict[str, str]]) -> float:
    """Return the training episodes' success averaged over the iterations.

    The sparse return is 1 on reaching the goal, else 0, so this is the area under the
    learning curve, per iteration.
    """
    return float(np.mean([float(r['train_return']) for r in rows]))


#: Measured with this bag (kinematic waypoint, batch 2048, raw observations, fresh episodes
#: every batch, the discriminator's absorbing states on, 20 argmax evaluation episodes), final
#: success after 20 iterations. One machine: LOGO 0.85 / 0.75 / 1.00 / 0.85 / 1.00 for seeds
#: 0-4, TRPO (sparse) 0.00 / 0.90 / 0.00 for seeds 0 / 2 / 3. Another (2-core AMD EPYC):
#: LOGO 1.00 / 1.00 / 1.00 for seeds 0-2, TRPO 1.00 / 0.15 / 0.20; with tanh as
#: 2 sigmoid(2x) - 1, LOGO 1.00 / 1.00 / 1.00 and TRPO 0.00 / 1.00 / 0.95. Sparse TRPO finds
#: this goal by chance on some seeds and then learns it, and which seeds do moves with every
#: change of the floating-point sums (CPUs, kernels), so its final argmax success over three
#: seeds ranges from 0.3 to 0.65 and cannot carry a margin. What guidance buys is learning
#: sooner: the mean training success over the 20 iterations (the area under the curve) was
#: LOGO 0.27 / 0.69 / 0.64 and TRPO 0.03 / 0.14 / 0.37 in that last run. So the test asks LOGO
#: to learn the task (final success) and to learn it sooner than sparse TRPO (that area).
#: Evaluating only after the last iteration leaves the training runs as they were (the
#: evaluation draws from its own generators).
SEEDS = (0, 1, 2)
ITERATIONS = 20


@pytest.mark.learning
@pytest.mark.slow
def test_logo_learns_the_waypoint_task_from_a_teleop_bag(tmp_path):
    drive = teleop.scripted_drive(teleop.task_like_goals(30, seed=1), pause=1.5)
    bag = teleop.write_record_bag(tmp_path / 'teleop', drive.events, 'mcap')
    common = ['--set', 'env.id=logo_agent/KinematicWaypoint-v0',
              '--set', f'train.iterations={ITERATIONS}', '--set', 'train.eval_episodes=20',
              '--set', f'train.eval_every={ITERATIONS}', '--set', 'train.tensorboard=false']
    logo_args = [str(ROOT / 'config/experiments/logo_waypoint.yaml'),
                 '--set', 'guidance.type=demonstrations', '--set', f'guidance.path={bag}',
                 '--set', 'guidance.checkpoint=null']
    trpo_args = [str(ROOT / 'config/experiments/trpo_waypoint.yaml')]
    runs = {(name, seed): logo_start(tmp_path / f'{name}{seed}.log', 'train', *args,
                                     '--run-dir', str(tmp_path / f'{name}{seed}'),
                                     '--set', f'train.seed={seed}', *common)
            for name, args in (('logo', logo_args), ('trpo', trpo_args)) for seed in SEEDS}
    success, area = {}, {}
    for (name, seed), proc in runs.items():
        proc.wait(timeout=900)
        log = (tmp_path / f'{name}{seed}.log').read_text(encoding='utf-8')
        assert proc.returncode == 0, log[-2000:]
        if name == 'logo':
            assert '30 segments' in log  # the hindsight report is logged
        rows = metrics(tmp_path / f'{name}{seed}')
        success[name, seed] = float(rows[-1]['eval_success_rate'])
        area[name, seed] = training_success(rows)
    logo_final = float(np.mean([success['logo', s] for s in SEEDS]))
    logo_area = float(np.mean([area['logo', s] for s in SEEDS]))
    trpo_area = float(np.mean([area['trpo', s] for s in SEEDS]))
    assert logo_final >= 0.7, success
    assert logo_area >= trpo_area + 0.2, (area, success)


def test_topic_names_of_a_namespaced_teleop_bag_are_detected(tmp_path):
    run = teleop.scripted_drive(GOALS[:2], topic_prefix='/tb3_1/')
    bag = teleop.write_record_bag(tmp_path / 'bag', run.events)
    obs, _ = load_demonstrations(str(bag), task='waypoint')
    assert len(obs) > 50
    assert TopicNames(namespace='/tb3_1').resolve('odom') == '/tb3_1/odom'
