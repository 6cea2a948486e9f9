"""The policy node's parameters: safe with no params file, as shipped in config/policy.yaml.

How every node coerces its parameters (lists as launch files pass them, say) is tested in
demo_recorder's test_node_skeleton.py.
"""
from pathlib import Path

from logo_agent.nodes.policy_node import PARAMETERS
from logo_agent.tasks.controller import ControllerConfig
from logo_agent.tasks.odom_watch import OdomWatchConfig
import yaml

ROOT = Path(__file__).resolve().parents[3]


def test_with_no_params_file_every_safety_stop_is_on():
    # `ros2 run logo_agent policy` with only -p task and waypoints (DEPLOY's run on the PC)
    # gets these: a goal timeout, the stale-data stops, the front stop, the odom checks.
    assert PARAMETERS['goal_timeout'] > 0
    assert 0 < PARAMETERS['sensor_timeout'] <= 1.0
    assert PARAMETERS['stop_distance'] > 0 and PARAMETERS['stop_half_angle'] > 0
    assert PARAMETERS['odom_gap'] <= PARAMETERS['sensor_timeout']
    ControllerConfig(**{k: PARAMETERS[k] for k in (
        'sensor_timeout', 'max_linear', 'max_angular', 'goal_tolerance', 'goal_timeout',
        'stop_distance', 'stop_half_angle', 'action_selection', 'seed')})
    OdomWatchConfig(jump_distance=PARAMETERS['odom_jump_distance'],
                    jump_angle=PARAMETERS['odom_jump_angle'], gap=PARAMETERS['odom_gap'],
                    settle=PARAMETERS['odom_settle'])


def test_the_shipped_params_file_and_the_defaults_agree_on_every_safety_stop():
    shipped = yaml.safe_load((ROOT / 'config' / 'policy.yaml').read_text(encoding='utf-8'))
    params = shipped['policy']['ros__parameters']
    for key in ('goal_timeout', 'sensor_timeout', 'stop_distance', 'stop_half_angle',
                'max_linear', 'max_angular'):
        assert params[key] == PARAMETERS[key], key
