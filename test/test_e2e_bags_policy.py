"""Demonstration bags end to end: policy node + sim node + recorder -> dataset -> logo train.

``logo record-demos`` starts the sim node (lockstep), the policy node with the shipped
behavior policy and the recorder across processes; the bag must read back as a dataset
whose actions are the behavior policy's own choices, and ``logo train`` must accept it as
its guidance source.
"""
import csv
import json
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]
BEHAVIOR = ROOT / 'src' / 'logo_agent' / 'logo_agent' / 'pretrained' / 'waypoint_behavior.npz'


def logo(*args, timeout=180):
    return subprocess.run([sys.executable, '-m', 'logo_agent.cli', *args],
                          capture_output=True, text=True, timeout=timeout,
                          env=dict(os.environ, OMP_NUM_THREADS='1'))


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('bags') / 'waypoint'
    result = logo('record-demos', '--task', 'waypoint', '--episodes', '3', '--seed', '5',
                  '--out', str(out))
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary['episodes'] == 3
    return out


def test_recorded_actions_are_the_behavior_policys_choices(bag):
    from logo_agent.core.demos import load_demonstrations
    from logo_agent.core.inference import NumpyPolicy

    obs, actions = load_demonstrations(str(bag), task='waypoint')
    assert obs.shape[1] == 3 and obs.shape[0] >= 100  # three episodes of tens of steps
    policy = NumpyPolicy.load(str(BEHAVIOR))
    choices = np.array([policy.act(o) for o in obs])
    agreement = float(np.mean(choices == actions))
    assert agreement >= 0.99, agreement
    assert len(set(actions.tolist())) >= 3  # it really drove: turns and straight runs


def test_logo_train_takes_the_bag_as_guidance(bag, tmp_path):
    run = tmp_path / 'run'
    result = logo('train', str(ROOT / 'src/logo_agent/config/experiments/logo_waypoint.yaml'),
                  '--run-dir', str(run), '--set', 'guidance.type=demonstrations',
                  '--set', f'guidance.path={bag}', '--set', 'guidance.checkpoint=null',
                  '--set', 'train.iterations=1', '--set', 'train.batch_size=256',
                  '--set', 'env.num_envs=2', '--set', 'train.eval_episodes=1')
    assert result.returncode == 0, result.stderr
    with open(run / 'metrics.csv', encoding='utf-8') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 1 and int(rows[0]['env_steps']) == 256
    assert (run / 'checkpoints' / 'latest.pt').is_file()


def test_a_bag_without_a_task_is_a_one_line_error(bag):
    from logo_agent.core.demos import DemonstrationError, load_demonstrations

    with pytest.raises(DemonstrationError, match='needs a task'):
        load_demonstrations(str(bag))


def test_deployment_run_in_realtime(tmp_path):
    """The deployment step: policy node drives the realtime sim node; path read from the bag."""
    from logo_agent.experiments.deploy import deploy

    result = deploy(str(BEHAVIOR), [(0.3, 1.0)], tmp_path / 'deploy', timeout=90)
    assert result['reached'] == 1 and result['reason'] == 'goal reached', result['reason']
    assert result['mode'] == 'realtime' and result['driving_commands'] >= 20
    x, y = result['path'][-1]
    assert abs(x - 0.3) < 0.1 and abs(y - 1.0) < 0.1
    assert (tmp_path / 'deploy' / 'deployment.json').is_file()


def test_without_the_front_stop_the_bag_holds_the_behaviors_own_drive(tmp_path):
    """A goal behind the cylinder: held by the front stop, or driven into without it.

    The front stop holds the robot until the episode times out (the bag records the node's
    edits); without it the behavior drives on and collides.
    """
    from logo_agent.experiments.record_demos import record_demos

    outcomes = {}
    for front_stop in (True, False):
        summary = record_demos(str(tmp_path / f'front_stop_{front_stop}'), 'obstacle', 1,
                               waypoints=[[0.0, 1.0]], front_stop=front_stop, timeout=120)
        outcomes[front_stop] = summary['results'][0]['outcome']
    assert outcomes == {True: 'timeout', False: 'collision'}


def test_in_a_world_without_the_cylinder_the_behavior_reaches_the_goal_behind_it(tmp_path):
    """The obstacle task's demonstrations where its behavior policy learned to drive.

    The same goal as above, recorded in the empty world: the behavior drives straight
    through where the cylinder stands and reaches it, and the bag reads as 9-dimensional
    obstacle-task observations with nothing in the lidar's range.
    """
    from logo_agent.core.demos import load_demonstration_set
    from logo_agent.experiments.record_demos import record_demos

    out = tmp_path / 'empty'
    summary = record_demos(str(out), 'obstacle', 1, waypoints=[[0.0, 1.0]], world='empty',
                           timeout=120)
    assert summary['world'] == 'empty'
    assert summary['results'][0]['outcome'] == 'reached'
    demos = load_demonstration_set(str(out), task='obstacle')
    assert demos.observations.shape[1] == 9
    assert np.all(demos.observations[:, 3:] == 3.5)
