"""The node skeleton every node runs on (demo_recorder.node_skeleton).

Parameters of any type coerced to their default's kind, a wrong one refused in one line;
graph endpoints named once discovery knows their node; rcl's argument errors as one line;
and (ROS, in a child process) run_node's exit: a stop signal ends the node with its context
up for its last words, which a second signal cannot cut short, and bad input is one line.
"""
import array
import dataclasses
import os
from pathlib import Path
import signal
import subprocess
import sys
import textwrap
import time
from types import SimpleNamespace
from typing import Tuple

from demo_recorder import node_skeleton
from demo_recorder.node_skeleton import (
    coerce_parameter, dataclass_parameters, EndpointNames, ListOf, NAME_GRACE, NUMBERS,
    ParameterError, ros_args_error, STRINGS,
)
from demo_recorder.record_node import PARAMETERS as RECORDER_PARAMETERS
import numpy as np
import pytest


@pytest.mark.parametrize('value, default, expected', [
    (10, 5.0, 10.0),                             # -p control_rate:=10
    (2.5, 5.0, 2.5), (3, 0, 3), (True, False, True), ('odom', 'x', 'odom'),
    (None, 5.0, 5.0),                            # unset: the default
    ([1, 0], NUMBERS, [1.0, 0.0]),               # ros2 run -p "waypoints:=[1, 0]"
    (array.array('d', [1.0, 0.5]), NUMBERS, [1.0, 0.5]),  # a params file's double array
    (np.array([1.0, 2.0]), NUMBERS, [1.0, 2.0]),
    ((0.1, 0.2, 0.3), ListOf(float, (0.0, 0.0, 0.0)), [0.1, 0.2, 0.3]),
    ('[1, 0]', NUMBERS, [1.0, 0.0]),             # ros2 launch ... waypoints:='[1, 0]'
    ('[1.0, 0]', NUMBERS, [1.0, 0.0]),           # mixed, which rcl refuses in a params file
    ('[0.5, -1, 2.0, 3]', NUMBERS, [0.5, -1.0, 2.0, 3.0]),
    ('[]', NUMBERS, []), ('', NUMBERS, []), (None, NUMBERS, []),
    (None, ListOf(float, (0.0, 0.0, 0.0)), []),  # -p start_pose:=[] reads as unset
    (['train.seed=3'], STRINGS, ['train.seed=3']), ("['/r1', '/r2']", STRINGS, ['/r1', '/r2']),
    (None, STRINGS, []),
])
def test_a_parameter_is_coerced_to_its_defaults_kind(value, default, expected):
    assert coerce_parameter('p', value, default) == expected


@pytest.mark.parametrize('value, default, message', [
    ('fast', 5.0, 'expected a number'), (True, 5.0, 'expected a number'),
    (2.5, 3, 'expected an integer'), (1, False, 'expected true or false'),
    (3, 'x', 'expected a string'),
    ('[a, b]', NUMBERS, 'expected a list of numbers'), ('1.0', NUMBERS, 'expected a list of'),
    ('[1.0, true]', NUMBERS, 'expected a list of numbers'), ('{x: 1}', NUMBERS, 'expected a'),
    ('[1.0, [2]]', NUMBERS, 'expected a list of numbers'), (5, NUMBERS, 'expected a list of'),
    ([1, 'a'], STRINGS, 'expected a list of strings'), ('a=1', STRINGS, 'expected a list of'),
])
def test_a_parameter_of_the_wrong_kind_is_one_line_naming_it(value, default, message):
    with pytest.raises(ParameterError) as err:
        coerce_parameter('waypoints', value, default)
    assert str(err.value).startswith(f'parameter waypoints: {message}')
    assert '\n' not in str(err.value)


@dataclasses.dataclass(frozen=True)
class _Config:
    rate: float = 10.0
    names: Tuple[str, ...] = ('a',)
    pose: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    empty: Tuple[float, ...] = ()


def test_a_config_dataclass_gives_the_parameter_defaults():
    assert dataclass_parameters(_Config) == {
        'rate': 10.0, 'names': ListOf(str, ('a',)), 'pose': ListOf(float, (0.0, 0.0, 0.0)),
        'empty': ListOf(float, ())}
    assert RECORDER_PARAMETERS['topics'] == ListOf(str, ('odom', 'scan', 'cmd_vel', 'goal_pose'))


def _endpoint(name: str, gid: int, namespace: str = '/') -> SimpleNamespace:
    return SimpleNamespace(node_name=name, node_namespace=namespace, endpoint_gid=[gid] * 16)


def test_an_endpoint_is_named_by_its_node():
    names = EndpointNames()
    assert names.owner(_endpoint('teleop', 1, '/robot1/')) == '/robot1/teleop'
    assert names.owner(_endpoint('teleop', 1, '/')) == '/teleop'


def test_an_unnamed_endpoint_is_unknown_only_after_the_grace_period():
    names = EndpointNames()
    unnamed = _endpoint('_NODE_NAME_UNKNOWN_', 2)
    assert names.owner(unnamed, now=100.0) is None
    assert names.owner(unnamed, now=100.0 + NAME_GRACE - 0.1) is None
    assert 'node is unknown' in names.owner(unnamed, now=100.0 + NAME_GRACE)
    assert names.owner(_endpoint('', 3), now=100.0 + NAME_GRACE) is None  # its own clock


def test_rcls_argument_errors_lose_their_source_locations():
    error = RuntimeError('Failed to parse yaml params file: Sequence should be of same type.'
                         ' Value type integer do not belong at line_num 3, at '
                         '/tmp/rcl/src/rcl_yaml_param_parser/parse.c:183')
    text = ros_args_error(error)
    assert '.c:' not in text and 'line_num 3' in text and '[1.0, 2.0]' in text


CHILD = textwrap.dedent('''
    import os, signal, sys, time
    import rclpy
    from demo_recorder.node_skeleton import run_node
    from std_msgs.msg import String

    def make():
        if '--fail' in sys.argv:
            raise ValueError('parameter rate: expected\\n a number')
        node = rclpy.create_node('skeleton_child')
        node.pub = node.create_publisher(String, 'last_words', 10)
        node.create_timer(0.05, lambda: print('ready', flush=True))
        if '--self-signal' in sys.argv:
            node.create_timer(0.2, lambda: signal_self(node))
        return node

    def signal_self(node):
        # The handler runs here, inside a callback, as it may run inside rclpy's C++ code.
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(100):  # the handler runs at the next bytecodes at the latest
            pass
        print('handler returned', flush=True)

    def last_words(node):
        node.pub.publish(String(data='bye'))  # raises if the context were shut down
        print('context', rclpy.ok(), flush=True)
        time.sleep(1.0)
        print('done', flush=True)

    sys.exit(run_node('child', make, sys.argv, on_exit=last_words,
                      stop_signals=(signal.SIGTERM,)))
''')


def _child(tmp_path: Path, *args: str) -> subprocess.Popen:
    script = tmp_path / 'child.py'
    script.write_text(CHILD, encoding='utf-8')
    return subprocess.Popen([sys.executable, str(script), *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ))


@pytest.mark.ros
def test_a_stop_signal_leaves_the_context_up_and_a_second_one_waits(tmp_path):
    proc = _child(tmp_path)
    try:
        assert proc.stdout.readline().strip() == 'ready', proc.stderr.read()
        proc.send_signal(signal.SIGTERM)
        line = proc.stdout.readline().strip()
        while line == 'ready':
            line = proc.stdout.readline().strip()
        assert line == 'context True'
        proc.send_signal(signal.SIGINT)  # during the last words: held off
        time.sleep(0.1)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert out.strip().splitlines()[-1] == 'done' and proc.returncode == 0, err


@pytest.mark.ros
def test_a_stop_signal_handler_returns_wherever_it_lands_and_spin_then_ends(tmp_path):
    """The handler never raises where the signal lands; the executor ends the spin.

    A handler that raised KeyboardInterrupt where it ran turned a signal landing in rclpy's
    message conversion into a RuntimeError traceback and exit status 1 (the policy node, on
    SIGHUP).
    """
    proc = _child(tmp_path, '--self-signal')
    try:
        out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    lines = [line.strip() for line in out.splitlines() if line.strip() != 'ready']
    assert lines == ['handler returned', 'context True', 'done'], (out, err)
    assert proc.returncode == 0 and 'Traceback' not in err, err


@pytest.mark.ros
def test_bad_input_is_one_line_naming_the_params_file(tmp_path):
    params = tmp_path / 'params.yaml'
    params.write_text('skeleton_child:\n  ros__parameters:\n    rate: fast\n')
    proc = _child(tmp_path, '--fail', '--ros-args', '--params-file', str(params))
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert err.strip() == f'child: parameter rate: expected a number (parameters from {params})'
    assert node_skeleton.one_line(ValueError('')) == 'ValueError'
