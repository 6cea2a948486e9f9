"""The learner node across processes.

Over ROS against two namespaced sim nodes, in-process with its defaults, Ctrl-C with a final
checkpoint, resuming a run directory, and bad parameters.
"""
import csv
import os
from pathlib import Path
import signal
import subprocess
import time

from demo_recorder.recipe import node_command, sim_command, start_process, stop_processes
import pytest
import yaml

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[3]
FAST = ['train.batch_size=128', 'train.eval_episodes=1', 'train.tensorboard=false',
        'train.plot=false']


def learner_cmd(*params, overrides=()):
    values = dict(kv.split(':=', 1) for kv in params)
    if overrides:
        values['overrides'] = list(overrides)
    return node_command('logo_agent.nodes.learner_node', '/lt', values,
                        installed=('logo_agent', 'learner'))


def metrics_rows(run_dir):
    with open(run_dir / 'metrics.csv', encoding='utf-8') as stream:
        return list(csv.DictReader(stream))


class Listener:
    """Collects the learner's ~/progress and ~/checkpoint messages."""

    def __init__(self):
        from diagnostic_msgs.msg import DiagnosticArray
        from logo_agent.envs.ros import RosLink
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from std_msgs.msg import String
        self.link = RosLink('learner_listener')
        self.node = self.link.node
        self.progress, self.checkpoints = [], []
        self.node.create_subscription(DiagnosticArray, '/lt/learner/progress',
                                      self.progress.append, 10)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(String, '/lt/learner/checkpoint',
                                      lambda m: self.checkpoints.append(m.data), latched)

    def close(self):
        self.link.close()


@pytest.fixture
def listener():
    lst = Listener()
    yield lst
    lst.close()


def run(cmd, timeout):
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                         env=dict(os.environ))
    assert out.returncode == 0, out.stderr[-3000:]
    return out


def test_learner_over_ros_against_two_namespaced_sims(tmp_path, listener):
    sims = [start_process(sim_command(ns, mode='lockstep', publish_clock=False, lidar=False))
            for ns in ('/lr1', '/lr2')]
    try:
        run_dir = tmp_path / 'ros_run'
        run(learner_cmd('backend:=ros', "namespaces:=['/lr1', '/lr2']", 'iterations:=2',
                        'ros_timeout:=30.0', f'run_dir:={run_dir}', overrides=FAST), 240)
    finally:
        stop_processes(sims, signal.SIGTERM)
    rows = metrics_rows(run_dir)
    assert [int(r['iteration']) for r in rows] == [0, 1]
    assert int(rows[-1]['env_steps']) == 256
    cfg = yaml.safe_load((run_dir / 'config.yaml').read_text())
    assert cfg['env']['id'] == 'logo_agent/RosWaypoint-v0' and cfg['env']['num_envs'] == 2
    assert cfg['env']['kwargs']['backend_kwargs']['namespaces'] == ['/lr1', '/lr2']
    assert (run_dir / 'checkpoints' / 'latest.pt').is_file()
    assert (run_dir / 'checkpoints' / 'latest.npz').is_file()
    deadline = time.monotonic() + 5
    while len(listener.progress) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert len(listener.progress) == 2
    values = {kv.key: kv.value for kv in listener.progress[-1].status[0].values}
    assert values['iteration'] == '1' and 'eval_return' in values
    assert listener.checkpoints and listener.checkpoints[-1].endswith('latest.pt')


def test_learner_defaults_to_logo_waypoint_in_pybullet(tmp_path):
    run_dir = tmp_path / 'default_run'
    out = run(learner_cmd('iterations:=1', f'run_dir:={run_dir}', overrides=FAST), 240)
    # One log line per iteration where the user looks (the node's log on the terminal).
    assert ']: iteration 1/1, 128 steps, train return' in out.stderr, out.stderr[-2000:]
    cfg = yaml.safe_load((run_dir / 'config.yaml').read_text())
    assert cfg['env']['id'] == 'logo_agent/BulletWaypoint-v0'
    assert cfg['algorithm']['name'] == 'logo' and cfg['guidance']['type'] == 'policy'
    assert cfg['guidance']['checkpoint'].endswith('pretrained/waypoint_behavior.pt')
    assert len(metrics_rows(run_dir)) == 1


def test_ctrl_c_writes_a_final_checkpoint_and_the_run_resumes(tmp_path, listener):
    run_dir = tmp_path / 'stop_run'
    config = ROOT / 'config' / 'experiments' / 'behavior_waypoint.yaml'
    proc = start_process(
        learner_cmd(f'config:={config}', 'iterations:=500', f'run_dir:={run_dir}',
                    overrides=FAST + ['train.checkpoint_every=1000', 'train.snapshot_every=0']),
        subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while len(listener.progress) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(listener.progress) >= 2, proc.stderr.read() if proc.poll() else ''
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err[-2000:]
    done = len(metrics_rows(run_dir))
    assert 2 <= done < 500
    from logo_agent.core.checkpoint import load_checkpoint
    latest = load_checkpoint(run_dir / 'checkpoints' / 'latest.pt')
    assert latest['trainer']['iteration'] == done
    # Same run_dir again: it resumes where it stopped and runs to the new total.
    run(learner_cmd(f'config:={config}', f'iterations:={done + 1}', f'run_dir:={run_dir}',
                    overrides=FAST), 120)
    rows = metrics_rows(run_dir)
    assert [int(r['iteration']) for r in rows] == list(range(done + 1))


def test_bad_parameters_fail_with_one_line(tmp_path):
    out = subprocess.run(learner_cmd('backend:=gazebo'), capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2 and 'parameter backend' in out.stderr
    assert 'Traceback' not in out.stderr
    out = subprocess.run(learner_cmd(f'config:={tmp_path / "none.yaml"}',
                                     f'run_dir:={tmp_path / "r"}'),
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and 'no such config file' in out.stderr
    assert 'Traceback' not in out.stderr
