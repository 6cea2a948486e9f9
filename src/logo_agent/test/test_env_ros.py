"""The ROS backend env against sim nodes in lockstep, in other processes."""
import math
import os
from pathlib import Path
import subprocess
import sys
import time
import warnings

import gymnasium
from gymnasium.utils.env_checker import check_env
from logo_agent.core.policies import Policy, RunningMeanStd
from logo_agent.envs.robot import register
from logo_agent.envs.ros import RosTimeoutError
from logo_agent.training.rollout import VectorRollout
import numpy as np
import pytest
import torch


pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[3]
SIM = ROOT / 'install' / 'turtlebot_sim' / 'lib' / 'turtlebot_sim' / 'sim'
FORWARD = 12


def start_sim(tmp, namespace, **params):
    cmd = [str(SIM)] if SIM.exists() else [sys.executable, '-m', 'turtlebot_sim.sim_node']
    cmd += ['--ros-args', '-r', f'__ns:={namespace}', '-p', 'mode:=lockstep',
            '-p', 'publish_clock:=false', '-p', 'cmd_vel_stamped:=true']
    for key, value in params.items():
        cmd += ['-p', f'{key}:={value}']
    log = open(tmp / f'{namespace.strip("/")}.log', 'w')
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=dict(os.environ))


@pytest.fixture(scope='module')
def sims(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('ros_env')
    procs = [start_sim(tmp, '/e1', world='empty', lidar='false'),
             start_sim(tmp, '/e2', world='empty', lidar='false'),
             start_sim(tmp, '/o1', world='obstacle', lidar_noise_std=0.0)]
    register()
    yield
    for proc in procs:
        proc.terminate()
    for proc in procs:
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()


def test_check_env_and_reach_a_waypoint_over_ros(sims):
    env = gymnasium.make('logo_agent/RosWaypoint-v0',
                         backend_kwargs={'namespace': '/e1', 'timeout': 30.0})
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        check_env(env.unwrapped, skip_render_check=True)
    # The sim starts at the origin facing +x, as the task's frame: (1, 0) is 1 m ahead.
    obs, info = env.reset(seed=0, options={'waypoint': (1.0, 0.0)})
    np.testing.assert_allclose(obs, [-0.5, 0.0, 0.0], atol=0.01)
    steps, term, trunc = 0, False, False
    while not (term or trunc):
        obs, reward, term, trunc, info = env.step(FORWARD)
        steps += 1
    # The same physics in-process takes 44 steps (test_env_robot); lockstep loses none.
    assert term and info['is_success'] and reward == 1.0 and 42 <= steps <= 46
    # Reset through reset_simulation: back at the start.
    obs, _ = env.reset(seed=1, options={'waypoint': (1.0, 0.0)})
    np.testing.assert_allclose(obs, [-0.5, 0.0, 0.0], atol=0.01)
    env.close()


def test_obstacle_over_ros_collides(sims):
    env = gymnasium.make('logo_agent/RosObstacle-v0',
                         backend_kwargs={'namespace': 'o1', 'timeout': 30.0})
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0, options={'waypoint': (0.0, 1.0)})
    assert obs.shape == (9,) and obs[3] < 0.5
    term = trunc = False
    while not (term or trunc):
        obs, reward, term, trunc, info = env.step(FORWARD)
    assert term and info['collision'] and reward == -1.0
    env.close()


def forward_policy(obs_dim: int) -> Policy:
    """Return a policy that picks FORWARD with probability ~1, whatever it observes."""
    policy = Policy(obs_dim, 15, discrete=True, hidden=(8,))
    with torch.no_grad():
        policy.net[-1].weight.zero_()
        policy.net[-1].bias.fill_(-30.0)
        policy.net[-1].bias[FORWARD] = 30.0
    return policy


def test_rollout_steps_two_robots_together_and_resets_finished_episodes(sims):
    # The trainer's one multi-env path (VectorRollout) over two namespaced robots: both are
    # split-step envs (commands to every robot before any reply is awaited), and a robot
    # whose episode ends starts its next one at the start pose while the other drives on.
    rollout = VectorRollout('logo_agent/RosWaypoint-v0',
                            {'backend_kwargs': {'namespaces': ['/e1', '/e2'], 'timeout': 30.0}},
                            num_envs=2, seed=3)
    try:
        assert [env.backend.namespace for env in rollout.split] == ['/e1', '/e2']
        batch, finished, _ = rollout.collect(forward_policy(3), RunningMeanStd(3), 110,
                                             torch.Generator().manual_seed(0))
    finally:
        rollout.close()
    term = batch.terminated.numpy()
    assert term[:, 0].any() and term[:, 1].any() and len(finished) >= 2
    for t, i in zip(*np.nonzero(term[:-1])):
        # Straight ahead (+x) the robot leaves the boundary (x >= G = 2) and misses every
        # waypoint (x_w <= 1): (x - x_w) / G >= 0.5 at the terminal step. The observation after
        # it is the new episode's first: at the start, (0 - x_w) / G <= 0.5 and 1 m short of
        # the waypoint line (y - y_w = -1, over G).
        assert batch.raw_obs[t, i, 0] >= 0.5 - 0.01
        assert batch.raw_obs[t + 1, i, 0] <= 0.5 + 0.01
        assert batch.raw_obs[t + 1, i, 1] == pytest.approx(-0.5, abs=0.01)


def test_trainer_style_copies_claim_distinct_robots(sims):
    kwargs = {'backend_kwargs': {'namespaces': ['/e1', '/e2'], 'timeout': 30.0}}
    a = gymnasium.make('logo_agent/RosWaypoint-v0', **kwargs)
    b = gymnasium.make('logo_agent/RosWaypoint-v0', **kwargs)
    c = gymnasium.make('logo_agent/RosWaypoint-v0', **kwargs)
    names = [e.unwrapped.backend.namespace for e in (a, b, c)]
    assert names[:2] == ['/e1', '/e2'] and names[2] == '/e1'
    a.reset(seed=0)
    a.step(FORWARD)
    c.reset(seed=0)  # c shares /e1 and resets it: a's episode is over
    *_, trunc, info = a.step(FORWARD)
    assert trunc and info['interrupted']
    for env in (a, b, c):
        env.close()


def test_missing_robot_times_out_with_a_clear_message(sims):
    env = gymnasium.make('logo_agent/RosWaypoint-v0',
                         backend_kwargs={'namespace': '/nobody', 'timeout': 1.0})
    t0 = time.monotonic()
    with pytest.raises(RosTimeoutError, match=r'no message on /nobody/odom within 1 s.*'
                                              r'turtlebot_sim sim'):
        env.reset(seed=0)
    assert time.monotonic() - t0 < 5.0
    env.close()


# Short episodes: within 80 random steps some reach the waypoint (terminated) and some run
# out of time (truncated, 30 steps). The start faces +y, so the near waypoints lie ahead.
SHORT = {'episode_seconds': 3.0, 'waypoint_y': 0.2, 'waypoint_x_range': [-0.2, 0.2],
         'goal_tolerance': 0.1, 'boundary': 0.4, 'start_pose': [0.0, 0.0, math.pi / 2]}
EPISODE_STEPS = 30


def test_trainer_rollout_steps_two_robots_together_with_correct_episodes(
        sims, record_backend_calls):

    kwargs = {'task_overrides': SHORT,
              'backend_kwargs': {'namespaces': ['/e1', '/e2'], 'timeout': 30.0}}
    batches = []
    for concurrent in (True, False):  # the robots together, then in turn (the reference)
        rollout = VectorRollout('logo_agent/RosWaypoint-v0', kwargs, 2, seed=4,
                                concurrent=concurrent)
        events = []
        try:
            if concurrent:
                assert [inner.backend.namespace for inner in rollout.split] == ['/e1', '/e2']
                record_backend_calls(rollout, events)
            torch.manual_seed(0)
            policy = Policy(3, 15, True, (16, 16))
            batches.append(rollout.collect(policy, RunningMeanStd(3), 80,
                                           torch.Generator().manual_seed(2)))
            events = list(events)  # (close() sends the stop commands)
        finally:
            rollout.close()
        if concurrent:  # both commands out before either reply is awaited, every step
            assert events == ([('send', 0), ('send', 1), ('receive', 0), ('receive', 1)]
                              * 80)
    (batch, finished, extra), (ref, ref_finished, ref_extra) = batches
    # Lockstep sims are deterministic: in turn or together, the same batch.
    np.testing.assert_array_equal(batch.raw_obs, ref.raw_obs)
    for key in ('next_obs', 'actions', 'rewards', 'terminated', 'truncated', 'log_probs'):
        assert torch.equal(getattr(batch, key), getattr(ref, key)), key
    assert finished == ref_finished and extra == ref_extra
    # Complete and consistent per robot: episodes chain, end right, restart at the start.
    term, trunc, rewards = (batch.terminated.numpy(), batch.truncated.numpy(),
                            batch.rewards.numpy())
    assert batch.raw_obs.shape == (80, 2, 3) and np.isfinite(batch.raw_obs).all()
    rms = RunningMeanStd(3)
    ended = reached = 0
    for i in range(2):
        length = 0
        for t in range(80):
            length += 1
            if t == 79:  # the cut bootstraps; a real episode end there still counts
                assert trunc[t, i] or term[t, i]
                ended += int(term[t, i] or length == EPISODE_STEPS)
                reached += int(rewards[t, i] == 1.0)
                break
            if not (term[t, i] or trunc[t, i]):
                assert rewards[t, i] == 0.0
                # the step's observation is where the next step starts
                assert torch.equal(batch.next_obs[t, i], torch.as_tensor(
                    rms.normalize(batch.raw_obs[t + 1, i]), dtype=batch.next_obs.dtype))
                continue
            ended += 1
            reached += int(rewards[t, i] == 1.0)
            assert term[t, i] != trunc[t, i]
            if trunc[t, i]:  # out of time, never rewarded
                assert length == EPISODE_STEPS and rewards[t, i] == 0.0
            else:  # reached (+1) or left the boundary (0)
                assert length <= EPISODE_STEPS and rewards[t, i] in (0.0, 1.0)
            # the next observation starts a fresh episode at the robot's start pose
            assert batch.raw_obs[t + 1, i][1] == pytest.approx(
                -SHORT['waypoint_y'] / SHORT['boundary'], abs=0.02)
            length = 0
    assert ended == len(finished) and reached == round(extra['train_success_rate'] * ended)
    assert term[:-1].any() and trunc[:-1].any()  # both kinds of episode end were exercised
