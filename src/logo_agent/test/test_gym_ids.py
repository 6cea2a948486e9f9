"""The ``logo_agent/`` Gymnasium ids: registered on import, checked, vectorised, rendered.

The ROS ids (``logo_agent/Ros*-v0``) need a robot or a sim node on the graph: their
``check_env`` is not run here (test_env_ros.py drives them over ROS).
"""
import os
import subprocess
import sys
import warnings

import gymnasium
from gymnasium.utils.env_checker import check_env
import logo_agent.envs  # noqa: F401 - registers the ids, as rl-zoo3's --gym-packages does
from logo_agent.envs.mujoco_sparse import NAMESPACED
from logo_agent.envs.robot import ENV_IDS
import numpy as np
import pytest
from stable_baselines3 import PPO

ROBOT_IDS = [i for i, kw in ENV_IDS.items() if kw['backend'] != 'ros']
ORANGE = np.array([255, 127, 14])   # the robot (matplotlib's tab:orange)
GREEN = np.array([44, 160, 44])     # the waypoint (tab:green)


def _pixels(image, colour):
    return np.argwhere(np.abs(image.astype(int) - colour).sum(-1) < 30)


@pytest.mark.parametrize('env_id', ROBOT_IDS)
def test_each_robot_id_passes_gymnasiums_checker_with_its_render_mode(env_id):
    env = gymnasium.make(env_id, render_mode='rgb_array')
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('error')  # any checker warning fails the test
            check_env(env.unwrapped)
        env.reset(seed=0)
        image = env.render()
        assert image.shape == (256, 256, 3) and image.dtype == np.uint8
        assert len(_pixels(image, ORANGE)) > 20 and len(_pixels(image, GREEN)) > 5
    finally:
        env.close()


@pytest.mark.parametrize('env_id', sorted(NAMESPACED))
def test_each_mujoco_id_makes_the_sparse_task_and_passes_the_checker(env_id):
    env = gymnasium.make(env_id)
    try:
        # The wrapped env on purpose (the sparse reward lives in the wrapper). Its checker
        # warnings are about gymnasium's own MuJoCo spaces (unbounded observations); the
        # checks that fail (API, determinism under a seed) raise.
        check_env(env, skip_render_check=True)
        env.reset(seed=0)
        _, _, _, _, info = env.step(env.action_space.sample())
        assert 'dense_reward' in info  # the sparse wrapper is there, not the dense env
        assert env.spec.id == env_id
    finally:
        env.close()


def test_the_image_follows_the_robot_along_its_path():
    env = gymnasium.make('logo_agent/KinematicWaypoint-v0', render_mode='rgb_array')
    env.reset(seed=3, options={'waypoint': [0.5, 1.0]})
    start = _pixels(env.render(), ORANGE).mean(0)
    for _ in range(20):
        env.step(12)   # 0.22 m/s straight ahead (the task's start faces +x): 0.44 m right
    image = env.render()
    moved = _pixels(image, ORANGE).mean(0)
    env.close()
    # Image columns grow rightwards: driving +x moves the robot by 0.44 m * 256 px / 4.4 m.
    assert moved[1] > start[1] + 20 and abs(moved[0] - start[0]) < 3
    blue = _pixels(image, np.array([31, 119, 180]))   # the path (tab:blue), behind the robot
    assert len(blue) > 10 and blue[:, 1].min() < moved[1] - 5


@pytest.mark.parametrize('env_id', ['logo_agent/Waypoint-v0', 'logo_agent/HopperSparse-v5'])
def test_make_vec_uses_our_vector_envs_and_steps_as_the_single_envs_do(env_id):
    vec = gymnasium.make_vec(env_id, num_envs=3)
    singles = [gymnasium.make(env_id) for _ in range(3)]
    try:
        assert type(vec).__name__ == 'LogoVectorEnv'
        obs, _ = vec.reset(seed=7)
        expected = np.stack([env.reset(seed=7 + i)[0] for i, env in enumerate(singles)])
        np.testing.assert_array_equal(obs, expected)
        rng = np.random.default_rng(0)
        for _ in range(5):
            actions = np.stack([vec.single_action_space.sample() for _ in range(3)])
            if hasattr(vec.single_action_space, 'n'):
                actions = rng.integers(0, vec.single_action_space.n, size=3)
            obs, reward, *_ = vec.step(actions)
            steps = [env.step(a) for env, a in zip(singles, actions)]
            np.testing.assert_array_equal(obs, np.stack([s[0] for s in steps]))
            np.testing.assert_array_equal(reward, [s[1] for s in steps])
    finally:
        vec.close()
        for env in singles:
            env.close()


def test_a_fresh_interpreter_finds_the_ids_by_importing_the_package_alone():
    # gymnasium's 'module:id' form and rl-zoo3's --gym-packages both only import the module.
    code = ('import gymnasium\n'
            "env = gymnasium.make('logo_agent.envs:logo_agent/Obstacle-v0')\n"
            'print(env.observation_space.shape)\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120, env=dict(os.environ))
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == '(9,)'


def test_stable_baselines3_learns_through_an_id():
    model = PPO('MlpPolicy', 'logo_agent/KinematicWaypoint-v0', n_steps=128, batch_size=64,
                n_epochs=1, seed=0, device='cpu')
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(256)
    assert model.num_timesteps == 256
    assert any(not np.array_equal(a.numpy(), b.detach().numpy())
               for a, b in zip(before, model.policy.parameters()))
