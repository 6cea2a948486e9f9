"""The robot envs over the in-process simulators: spec, rewards, termination, determinism."""
import math
import warnings

import gymnasium
from gymnasium.utils.env_checker import check_env
from logo_agent.envs.robot import ENV_IDS, register
import numpy as np
import pytest

IN_PROCESS = [env_id for env_id, kw in ENV_IDS.items() if kw['backend'] != 'ros']
FORWARD_FAST = 12   # (0.22 m/s, 0 rad/s) in config/tasks/*.yaml
STOP = 2            # (0, 0)
TURN_LEFT = 4       # (0, 1.5 rad/s): 0.15 rad a step


@pytest.fixture(scope='module', autouse=True)
def _registered():
    register()
    register()  # idempotent


@pytest.mark.parametrize('env_id', IN_PROCESS)
def test_check_env_passes(env_id):
    env = gymnasium.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter('error')  # any checker warning fails the test
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_spaces_follow_the_task():
    env = gymnasium.make('logo_agent/BulletObstacle-v0')
    assert env.action_space == gymnasium.spaces.Discrete(15)
    assert env.observation_space.shape == (9,)
    env.close()
    env = gymnasium.make('logo_agent/KinematicWaypoint-v0')
    assert env.observation_space.shape == (3,)
    env.close()


def test_driving_straight_reaches_a_waypoint_ahead():
    env = gymnasium.make('logo_agent/KinematicWaypoint-v0', reward='dense')
    # The robot starts at the origin facing +x (the paper's task frame).
    obs, info = env.reset(seed=0, options={'waypoint': (1.0, 0.0)})
    np.testing.assert_allclose(obs, [-0.5, 0.0, 0.0], atol=1e-6)
    obs, reward, term, trunc, info = env.step(FORWARD_FAST)
    # One period at 0.22 m/s: x = 0.022, d_t = 0.978, heading error 0.
    assert reward == pytest.approx(-0.166 * 0.978, abs=1e-6)
    assert info['sparse_reward'] == 0.0 and not (term or trunc)
    steps = 1
    while not (term or trunc):
        obs, reward, term, trunc, info = env.step(FORWARD_FAST)
        steps += 1
    # |x - 1| <= 0.05 first holds at x = 0.022 k >= 0.95, k = 44.
    assert steps == 44 and term and info['is_success'] and reward == 10.0
    env.close()


def test_sparse_reward_and_leaving_the_boundary():
    env = gymnasium.make('logo_agent/KinematicWaypoint-v0')
    env.reset(seed=0, options={'waypoint': (1.0, 1.0)})
    rewards = []
    term = trunc = False
    while not (term or trunc):
        _, reward, term, trunc, info = env.step(FORWARD_FAST)
        rewards.append(reward)
    # Straight along +x misses (1, 1) and leaves |x| >= 2 after 2 / 0.022 = 91 steps.
    assert term and info['out_of_bounds'] and not info['is_success']
    assert len(rewards) == 91 and set(rewards) == {0.0}
    assert info['dense_reward'] == -1.0
    env.close()


def test_truncation_after_twenty_seconds():
    env = gymnasium.make('logo_agent/KinematicWaypoint-v0')
    env.reset(seed=3)
    for step in range(1, 201):
        _, _, term, trunc, _ = env.step(STOP)
        assert not term
        if step < 200:
            assert not trunc
    assert trunc
    env.close()


@pytest.mark.parametrize('env_id', ['logo_agent/KinematicObstacle-v0',
                                    'logo_agent/BulletObstacle-v0'])
def test_obstacle_collision_ends_with_minus_one(env_id):
    env = gymnasium.make(env_id)
    obs, _ = env.reset(seed=0, options={'waypoint': (0.0, 1.0)})
    # The task world's cylinder (radius 0.2 m) stands at (0, 0.5), 86 degrees to the left of
    # the lidar: the sectors centred at 60 and 120 degrees see it, the others do not.
    assert obs[4] < 0.5 and obs[5] < 0.5 and obs[3] > 1.0 and np.all(obs[6:9] > 1.0)
    for _ in range(10):  # 1.5 rad to the left: facing the cylinder
        obs, reward, term, trunc, info = env.step(TURN_LEFT)
    assert obs[3] < 0.5 and not (term or trunc)
    while not (term or trunc):
        obs, reward, term, trunc, info = env.step(FORWARD_FAST)
    assert term and info['collision'] and reward == -1.0
    assert info['pose'][1] < 0.3   # the body touches the near face, 0.3 m from the start
    env.close()


def test_waypoint_draws_and_determinism():
    env = gymnasium.make('logo_agent/BulletWaypoint-v0')
    rng = np.random.default_rng(7)
    actions = rng.integers(0, 15, size=60)

    def rollout(seed):
        obs, info = env.reset(seed=seed)
        out = [obs]
        for a in actions:
            obs, *_ = env.step(a)
            out.append(obs)
        return info['waypoint'], np.array(out)

    wp_a, traj_a = rollout(11)
    wp_b, traj_b = rollout(11)
    wp_c, _ = rollout(12)
    np.testing.assert_array_equal(wp_a, wp_b)
    np.testing.assert_allclose(traj_a, traj_b, atol=1e-9)
    assert not np.allclose(wp_a, wp_c)
    assert wp_a[1] == 1.0 and -1.0 <= wp_a[0] <= 1.0
    env.close()


def test_turning_in_place_keeps_the_position_and_wraps_heading():
    env = gymnasium.make('logo_agent/KinematicWaypoint-v0')
    env.reset(seed=0, options={'waypoint': (0.0, 1.0)})
    for _ in range(30):  # 30 * 0.15 rad = 4.5 rad to the left
        obs, *_ = env.step(TURN_LEFT)
    assert obs[0] == pytest.approx(0.0, abs=1e-6) and obs[1] == pytest.approx(-0.5, abs=1e-6)
    # heading 4.5 rad, the waypoint's bearing pi/2: 4.5 - pi/2 = 2.93 lies in [-pi, pi)
    assert obs[2] == pytest.approx(4.5 - math.pi / 2, abs=1e-5)
    for _ in range(3):  # 0.45 rad more: 3.38 wraps to 3.38 - 2 pi
        obs, *_ = env.step(TURN_LEFT)
    assert obs[2] == pytest.approx(4.95 - math.pi / 2 - 2 * math.pi, abs=1e-5)
    env.close()


def test_bad_arguments_are_clear():
    with pytest.raises(ValueError, match='reward: expected one of'):
        gymnasium.make('logo_agent/KinematicWaypoint-v0', reward='shaped')
    with pytest.raises(ValueError, match='backend: expected'):
        gymnasium.make('logo_agent/KinematicWaypoint-v0', backend='gazebo')


@pytest.mark.learning
def test_sb3_contrib_trpo_learns_on_a_robot_env():
    from sb3_contrib import TRPO
    from stable_baselines3.common.logger import Logger
    env = gymnasium.make('logo_agent/KinematicWaypoint-v0', reward='dense')
    model = TRPO('MlpPolicy', env, n_steps=256, batch_size=128, seed=0, verbose=0,
                 policy_kwargs={'net_arch': [32, 32]})
    model.set_logger(Logger(None, []))  # sb3's default logger makes a /tmp/SB3-* directory
    model.learn(total_timesteps=512)
    assert model.num_timesteps >= 512
    action, _ = model.predict(env.observation_space.sample(), deterministic=True)
    assert env.action_space.contains(int(action))
    env.close()


def _drive(env, seed, steps=60, actions=(TURN_LEFT,) * 10 + (FORWARD_FAST,) * 50):
    """Turn to face the task world's cylinder, then drive at it (it stays inside one sector)."""
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for action in actions[:steps]:
        obs, _, term, trunc, _ = env.step(action)
        out.append(obs)
        if term or trunc:
            break
    return np.array(out)


@pytest.mark.parametrize('model', ['lds01', 'lds02', 'lds03'])
def test_a_driver_lidar_model_observes_the_same_obstacle(model):
    """Scans in a real driver's conventions read as the same sectors (to a bin) as ideal ones.

    Same seed, same drive: the poses are identical, and each sector minimum may only move by
    what the driver's layout changes (LDS-02 points sit up to one degree off the ideal beams,
    mm rounding), never by a misread 0.0 or NaN.
    """
    ideal = _drive(gymnasium.make('logo_agent/KinematicObstacle-v0'), seed=4)
    driver_env = gymnasium.make('logo_agent/KinematicObstacle-v0', lidar_model=model)
    driver = _drive(driver_env, seed=4)
    scan = driver_env.unwrapped.backend.receive().scan
    assert scan.angle_increment is not None  # read by its geometry, not as a bare array
    assert np.array_equal(ideal[:, :3], driver[:, :3])
    near = ideal[:, 3:] < 3.0
    assert near.any()  # the drive does pass the cylinder
    assert np.max(np.abs(ideal[:, 3:] - driver[:, 3:])) < 0.06


def test_random_lidar_model_draws_every_driver_per_episode():
    env = gymnasium.make('logo_agent/KinematicObstacle-v0', lidar_model='random')
    drawn = []
    for seed in range(12):
        env.reset(seed=seed)
        drawn.append(env.unwrapped.backend._lidar.name)
    assert set(drawn) == {'ideal', 'gazebo', 'lds01', 'lds02', 'lds03'}
    again = gymnasium.make('logo_agent/KinematicObstacle-v0', lidar_model='random')
    for seed, name in enumerate(drawn):
        again.reset(seed=seed)
        assert again.unwrapped.backend._lidar.name == name  # the seed decides


def test_lidar_model_errors_name_the_problem():
    from logo_agent.envs.robot import RobotEnv
    with pytest.raises(ValueError, match='lidar_model: expected names'):
        RobotEnv(task='obstacle', lidar_model='lds04')
    with pytest.raises(ValueError, match="sim node's lidar_model parameter"):
        RobotEnv(task='obstacle', backend='ros', lidar_model='lds02')
