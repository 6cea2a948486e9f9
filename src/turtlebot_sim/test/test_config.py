"""World and robot YAML loading: good files load, bad ones name the key and the file."""
import math

import numpy as np
import pytest
from turtlebot_sim.types import ConfigError, LidarConfig, load_robot_config, RobotConfig
from turtlebot_sim.worlds import available_worlds, load_world, ObstacleField, WorldError


def test_shipped_worlds_load() -> None:
    assert {'empty', 'obstacle', 'cluttered'} <= set(available_worlds())
    empty = load_world('empty')
    assert empty.obstacles == ()
    assert empty.start_pose == pytest.approx((0.0, 0.0, math.pi / 2))
    obstacle = load_world('obstacle')
    assert len(obstacle.obstacles) == 1
    cyl = obstacle.obstacles[0]
    assert cyl.kind == 'cylinder' and cyl.position == (0.0, 0.5) and cyl.radius == 0.1
    cluttered = load_world('cluttered')
    assert {o.kind for o in cluttered.obstacles} == {'box', 'cylinder'}


def test_burger_facts() -> None:
    robot = load_robot_config('burger')
    assert robot.wheel_radius == 0.033 and robot.wheel_separation == 0.160
    assert robot.max_linear_velocity == 0.22 and robot.max_angular_velocity == 2.84
    assert robot.base_scan_offset == (-0.032, 0.0, 0.172)
    assert robot.lidar == LidarConfig(360, 0.12, 3.5, 0.01, 5.0)


def write(tmp_path, text: str):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    return path


@pytest.mark.parametrize('text, key', [
    ('obstacles:\n  - {type: cylinder, position: [0, 1], radius: -1, height: 1}\n',
     'obstacles[0].radius'),
    ('obstacles:\n  - {type: box, position: [0, 1]}\n', 'obstacles[0].size'),
    ('obstacles:\n  - {type: box, position: [0, 1], size: [1, 1]}\n', 'obstacles[0].size'),
    ('obstacles:\n  - {type: sphere, position: [0, 1]}\n', 'obstacles[0].type'),
    ('obstacles:\n  - {type: cylinder, radius: 1, height: 1}\n', 'obstacles[0].position'),
    ('obstacles:\n  - {type: cylinder, position: [0, 1], radius: 1, height: 1, colour: 2}\n',
     "'colour'"),
    ('start_pose: [0, 0]\n', 'start_pose'),
    ('start_pose: [0, .nan, 0]\n', 'start_pose[1]'),
    ('obstacle: []\n', "'obstacle'"),
    ('obstacles: {a: 1}\n', 'obstacles'),
    ('- 1\n- 2\n', 'top level'),
    ('obstacles: [\n', 'not valid YAML'),
])
def test_malformed_world_names_key_and_file(tmp_path, text: str, key: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(WorldError) as info:
        load_world(str(path))
    message = str(info.value)
    assert str(path) in message and key in message
    assert '\n' not in message


def test_unknown_world_lists_known_ones() -> None:
    with pytest.raises(WorldError, match='known worlds: .*obstacle'):
        load_world('no_such_world')


def test_robot_config_validation(tmp_path) -> None:
    with pytest.raises(ConfigError, match='max_linear_velocity'):
        RobotConfig(max_linear_velocity=-1.0)
    with pytest.raises(ConfigError, match='range_min'):
        LidarConfig(range_min=4.0)
    path = tmp_path / 'bot.yaml'
    path.write_text('bot:\n  wheel_radius: 0.05\n  wheel_radus: 1\n')
    with pytest.raises(ConfigError) as info:
        load_robot_config(str(path))
    assert 'wheel_radus' in str(info.value) and str(path) in str(info.value)
    path.write_text('bot:\n  lidar: {num_beams: 0}\n')
    with pytest.raises(ConfigError, match='lidar.num_beams'):
        load_robot_config(str(path))


def test_obstacle_field_clearance() -> None:
    field = ObstacleField(load_world('cluttered').obstacles)
    points = np.array([[0.0, 0.0], [1.9, -0.3], [0.3, 0.7]])
    clearance = field.clearance(points)
    assert clearance[1] == pytest.approx(0.1)          # east wall face at x = 2.0
    assert clearance[2] == 0.0                         # inside a cylinder
    assert 0.0 < clearance[0] < 1.0
    assert np.isinf(ObstacleField(()).clearance(points)).all()
    # One point on Python floats (the simulators' per-step check): the same distances.
    grid = np.random.default_rng(0).uniform(-2.5, 2.5, (500, 2))
    np.testing.assert_allclose([field.point_clearance(x, y) for x, y in grid],
                               field.clearance(grid), rtol=1e-12, atol=1e-12)
    assert ObstacleField(()).point_clearance(0.0, 0.0) == math.inf
