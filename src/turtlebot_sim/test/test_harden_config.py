"""Hardening: property tests of the world, robot and sim-node configuration.

Mangled world and robot files (unknown keys, wrong types, out-of-range values) raise a one-line
``ConfigError`` naming the key and the file; sim-node parameters (ROS parameters, so there is
no file of ours) name the parameter.
"""
import dataclasses
import math
import os
import tempfile

from demo_recorder.node_skeleton import coerce_parameter, ParameterError
from hypothesis import given, HealthCheck, settings, strategies as st
import pytest
from turtlebot_sim.node_config import SimNodeConfig
from turtlebot_sim.sim_node import PARAMETERS, sim_config
from turtlebot_sim.types import ConfigError, load_robot_config, RobotConfig
from turtlebot_sim.worlds import load_world
import yaml

SETTINGS = settings(max_examples=100, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])
NOT_A_NUMBER = st.one_of(st.text(max_size=6), st.booleans(), st.none(),
                         st.lists(st.integers(), max_size=2),
                         st.dictionaries(st.text(max_size=3), st.integers(), max_size=1),
                         st.just(float('nan')), st.just(float('inf')))
ANY = st.one_of(NOT_A_NUMBER, st.integers(), st.floats())
WORLD = {'name': 'w', 'start_pose': [0.0, 0.0, 1.57], 'obstacles': [
    {'type': 'cylinder', 'position': [0.0, 0.5], 'radius': 0.1, 'height': 0.5},
    {'type': 'box', 'position': [1.0, 0.0], 'size': [0.2, 0.2, 0.3], 'yaw': 0.1}]}
ROBOT = {f.name: getattr(RobotConfig(), f.name) for f in dataclasses.fields(RobotConfig)}
ROBOT['base_scan_offset'] = list(ROBOT['base_scan_offset'])
ROBOT['lidar'] = dataclasses.asdict(ROBOT['lidar'])
ROBOT_NUMBERS = [k for k, v in ROBOT.items() if isinstance(v, float)]
LIDAR_NUMBERS = [f'lidar.{k}' for k in ROBOT['lidar']]


def _write(data) -> str:
    fd, path = tempfile.mkstemp(prefix='harden-', suffix='.yaml')
    with os.fdopen(fd, 'w') as f:
        yaml.safe_dump(data, f)
    return path


def _refused(loader, data, *names):
    path = _write(data)
    try:
        with pytest.raises(ConfigError) as err:
            loader(path)
    finally:
        os.unlink(path)
    msg = str(err.value)
    assert '\n' not in msg, msg
    assert path in msg, f'file not named in {msg!r}'
    for name in names:
        assert name in msg, f'{name!r} not named in {msg!r}'


def _copy(data):
    return yaml.safe_load(yaml.safe_dump(data))


def test_base_world_and_robot_load():
    path = _write(WORLD)
    try:
        assert len(load_world(path).obstacles) == 2
    finally:
        os.unlink(path)
    path = _write({'burger': ROBOT})
    try:
        assert load_robot_config(path) == RobotConfig()
    finally:
        os.unlink(path)


# -- worlds ----------------------------------------------------------------------------------
@SETTINGS
@given(name=st.text('abcdefghijklmnopqrstuvwxyz_', min_size=1, max_size=10), value=ANY,
       where=st.sampled_from(['top', 'cylinder', 'box']))
def test_world_unknown_key(name, value, where):
    data = _copy(WORLD)
    if where == 'top':
        if name in data or name == 'description':
            return
        data[name] = value
    else:
        entry = data['obstacles'][0 if where == 'cylinder' else 1]
        if name in entry or name in ('yaw', 'size', 'radius', 'height'):
            return
        entry[name] = value
    _refused(load_world, data, repr(name))


@SETTINGS
@given(key=st.sampled_from(['start_pose', 'obstacles[0].position', 'obstacles[0].radius',
                            'obstacles[0].height', 'obstacles[1].size', 'obstacles[1].yaw',
                            'obstacles[1].position']),
       value=NOT_A_NUMBER, index=st.integers(0, 2))
def test_world_wrong_type_or_non_finite(key, value, index):
    data = _copy(WORLD)
    if key == 'start_pose':
        data['start_pose'][index] = value
        named = 'start_pose'
        if value is None:
            data['start_pose'] = 'x'
    elif '.' in key:
        i = int(key[len('obstacles[')])
        field = key.split('.', 1)[1]
        target = data['obstacles'][i]
        if isinstance(target[field], list):
            target[field][index % len(target[field])] = value
        else:
            target[field] = value
        named = key
    _refused(load_world, data, named)


@SETTINGS
@given(key=st.sampled_from(['radius', 'height']), value=st.floats(max_value=0.0))
def test_world_non_positive_sizes(key, value):
    data = _copy(WORLD)
    data['obstacles'][0][key] = value
    _refused(load_world, data, f'obstacles[0].{key}')


@pytest.mark.parametrize('text', ['obstacles: [unclosed', '[1, 2]', 'obstacles: 3',
                                  'obstacles: [{type: sphere, position: [0, 0]}]'])
def test_world_malformed_files(tmp_path, text):
    path = tmp_path / 'w.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_world(str(path))
    assert str(path) in str(err.value) and '\n' not in str(err.value)


# -- robot -----------------------------------------------------------------------------------
@SETTINGS
@given(key=st.sampled_from(ROBOT_NUMBERS + LIDAR_NUMBERS), value=NOT_A_NUMBER)
def test_robot_wrong_type(key, value):
    data = _copy(ROBOT)
    if key.startswith('lidar.'):
        data['lidar'][key.split('.')[1]] = value
    else:
        data[key] = value
    _refused(load_robot_config, {'burger': data}, key)


@SETTINGS
@given(key=st.sampled_from([k for k in ROBOT_NUMBERS if k != 'base_footprint_to_base_link_z']
                           + ['lidar.range_max', 'lidar.rate']),
       value=st.floats(max_value=0.0))
def test_robot_non_positive(key, value):
    data = _copy(ROBOT)
    if key.startswith('lidar.'):
        data['lidar'][key.split('.')[1]] = value
    else:
        data[key] = value
    _refused(load_robot_config, {'burger': data}, key)


@SETTINGS
@given(value=st.one_of(NOT_A_NUMBER, st.lists(st.floats(), max_size=5).filter(
    lambda v: len(v) != 3)))
def test_robot_base_scan_offset(value):
    data = _copy(ROBOT)
    data['base_scan_offset'] = value
    _refused(load_robot_config, {'burger': data}, 'base_scan_offset')


@SETTINGS
@given(name=st.text('abcdefghijklmnopqrstuvwxyz_', min_size=1, max_size=10), value=ANY,
       in_lidar=st.booleans())
def test_robot_unknown_key(name, value, in_lidar):
    data = _copy(ROBOT)
    target = data['lidar'] if in_lidar else data
    if name in target:
        return
    target[name] = value
    _refused(load_robot_config, {'burger': data}, name)


# -- sim node parameters ---------------------------------------------------------------------
FIELDS = {f.name: f for f in dataclasses.fields(SimNodeConfig)}
POSITIVE = ['control_period', 'odom_rate', 'scan_rate', 'idle_republish_period',
            'reject_factor', 'physics_timestep', 'cmd_vel_check_period']


def _node_config(**params):
    """Coerce each ROS parameter and build the config, as the node does."""
    return sim_config({name: coerce_parameter(name, value, PARAMETERS[name])
                       for name, value in params.items()})


@SETTINGS
@given(name=st.sampled_from(sorted(FIELDS)), value=ANY)
def test_node_parameter_wrong_type_or_value_names_it(name, value):
    try:
        _node_config(**{name: value})
    except (ConfigError, ParameterError) as err:
        assert name in str(err) and '\n' not in str(err), str(err)


@SETTINGS
@given(name=st.sampled_from(POSITIVE), value=st.one_of(
    st.floats(max_value=0.0), st.just(float('nan')), st.just(float('inf')),
    st.integers(max_value=0)))
def test_node_parameter_out_of_range_names_it(name, value):
    with pytest.raises(ConfigError) as err:
        _node_config(**{name: value})
    assert name in str(err.value)


@SETTINGS
@given(value=st.one_of(st.floats(max_value=0.0, exclude_max=True), st.just(float('nan')),
                       st.just(float('inf')), st.integers(max_value=-1)))
def test_cmd_timeout_below_zero_or_not_finite_names_it(value):
    # 0 is valid: it holds the last command, like the real robot.
    with pytest.raises(ConfigError) as err:
        _node_config(cmd_timeout=value)
    assert 'cmd_timeout' in str(err.value)


@pytest.mark.parametrize('params,name', [
    ({'mode': 'fast'}, 'mode'), ({'solver': 'x'}, 'solver'), ({'world': ''}, 'world'),
    ({'reject_factor': 0.5}, 'reject_factor'), ({'lidar_noise_std': -0.1}, 'lidar_noise_std'),
    ({'lidar_noise_std': math.nan}, 'lidar_noise_std'),
    ({'solver_iterations': 0}, 'solver_iterations'), ({'start_pose': [1.0, 2.0]}, 'start_pose'),
    ({'start_pose': [1.0, math.inf, 0.0]}, 'start_pose'),
    ({'start_randomization': [0.1, -0.1, 0.0]}, 'start_randomization'),
])
def test_node_parameter_examples(params, name):
    with pytest.raises(ConfigError) as err:
        _node_config(**params)
    assert name in str(err.value)
