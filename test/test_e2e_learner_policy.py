"""End to end across processes: the policy node hot-reloads what the learner node publishes."""
import json
import os
from pathlib import Path
import subprocess
import sys
import threading
import time

import pytest

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]
LIB = ROOT / 'install' / 'logo_agent' / 'lib' / 'logo_agent'


def launch(name, module, params):
    exe = [str(LIB / name)] if (LIB / name).exists() else [sys.executable, '-m', module]
    cmd = exe + ['--ros-args', '-r', '__ns:=/hot']
    for kv in params:
        cmd += ['-p', kv]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ))


def test_policy_node_reloads_the_learners_checkpoints(tmp_path):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import String

    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    node = rclpy.create_node('hot_watch', context=ctx)
    statuses = []
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(String, '/hot/policy/status',
                             lambda m: statuses.append(json.loads(m.data)), latched)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    run_dir = tmp_path / 'run'
    config = ROOT / 'config' / 'experiments' / 'behavior_waypoint.yaml'
    policy = launch('policy', 'logo_agent.nodes.policy_node',
                    ['checkpoint_topic:=/hot/learner/checkpoint', 'waypoints:=[0.0, 1.0]'])
    learner = None
    try:
        deadline = time.monotonic() + 60
        while not statuses and time.monotonic() < deadline:
            time.sleep(0.05)
        assert statuses and 'pretrained' in statuses[-1]['policy']
        learner = launch('learner', 'logo_agent.nodes.learner_node', [
            f'config:={config}', 'iterations:=2', f'run_dir:={run_dir}',
            "overrides:=['train.batch_size=128', 'train.eval_episodes=1', "
            "'train.tensorboard=false', 'train.plot=false']"])
        assert learner.wait(timeout=180) == 0, learner.stderr.read()[-2000:]
        latest = str(run_dir / 'checkpoints' / 'latest.pt')
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not (
                statuses[-1]['policy'] == latest and statuses[-1]['reloads'] >= 1):
            time.sleep(0.05)
        assert statuses[-1]['policy'] == latest, statuses[-1]
        assert statuses[-1]['error'] == ''
    finally:
        for proc in (learner, policy):
            if proc is not None and proc.poll() is None:
                proc.terminate()
                proc.wait(timeout=10)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
