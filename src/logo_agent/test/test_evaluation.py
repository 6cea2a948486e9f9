"""training.evaluation: the one evaluation loop reproduces three reference loops.

The expected numbers were computed with the reference loops: ``trainer.evaluate`` (torch policy
+ normaliser, mean action), the ship CLI's ``evaluate_policy`` and the pipeline's ``evaluate``
(NumpyPolicy, argmax or sampled with a generator per episode seeded (seed, episode)), on the
shipped policies, seeds 1000.. unless noted. Two figures of the ship CLI are not reproduced on
purpose: its path length skipped the first step's displacement (it started from the pose after
step 1; now every loop starts from the task's start pose, as the pipeline's did), and its
sampled actions came from one generator shared by all episodes (now one per episode, as the
pipeline's).
"""
import math

import gymnasium
from logo_agent.core.checkpoint import load_checkpoint, policy_from_checkpoint
from logo_agent.core.inference import NumpyPolicy
from logo_agent.core.paths import PRETRAINED_DIR
from logo_agent.core.policies import Policy, RunningMeanStd
from logo_agent.envs import register_all
from logo_agent.envs.vector import InProcessEnvs
from logo_agent.experiments.pipeline import evaluate as pipeline_evaluate
from logo_agent.experiments.ship import evaluate_policy
from logo_agent.training.evaluation import (
    evaluate, evaluate_side_by_side, EvaluationWorker, ROW_KEYS, summarize, SUMMARY_KEYS,
)
import numpy as np
import pytest
import torch


@pytest.fixture(scope='module', autouse=True)
def _registered():
    register_all()


def test_the_trainers_numbers_on_a_discrete_robot_policy():
    policy, rms = policy_from_checkpoint(load_checkpoint(
        str(PRETRAINED_DIR / 'waypoint_behavior.pt')))
    env = gymnasium.make('logo_agent/KinematicWaypoint-v0', reward='dense')
    try:
        rows = evaluate(policy, env, 10, 1000, rms)
    finally:
        env.close()
    out = summarize(rows, 'eval_')
    # Pinned: this evaluation of the shipped behavior policy (the paper's task geometry). The
    # trainer's own evaluation loop gave the same numbers to the last digit on the policies
    # shipped before (CHANGELOG.md); a change here is a change of what evaluate() computes.
    assert out['eval_return'] == pytest.approx(-15.971069946148464, rel=1e-12)
    assert out['eval_return_std'] == pytest.approx(12.652253755089731, rel=1e-12)
    assert out['eval_success_rate'] == 0.9
    assert out['eval_collision_rate'] == 0.0
    assert [set(r) for r in rows] == [set(ROW_KEYS)] * 10
    assert set(out) == {'eval_' + k for k in SUMMARY_KEYS}


def test_the_trainers_numbers_on_a_continuous_policy_without_task_info():
    env = gymnasium.make('InvertedDoublePendulum-v5')
    dim = env.observation_space.shape[0]
    with torch.random.fork_rng():
        torch.manual_seed(3)
        policy = Policy(dim, env.action_space.shape[0], False, (16, 16), 'tanh')
    rms = RunningMeanStd(dim)
    rms.update(np.random.default_rng(0).normal(size=(50, dim)))
    try:
        out = summarize(evaluate(policy, env, 5, 7, rms))
        expected = _trainer_returns(policy, rms, env, 5, 7)
    finally:
        env.close()
    # MuJoCo amplifies the last bit of a CPU's float arithmetic over an episode (the reference
    # 95.11899439247402 / 20.993641459253393 are 95.1189943... / 20.9936415... on another
    # CPU), so the trainer's loop runs here, on this machine, for the comparison.
    assert out['return'] == pytest.approx(np.mean(expected), rel=1e-12)
    assert out['return_std'] == pytest.approx(np.std(expected), rel=1e-12)
    assert out['return'] == pytest.approx(95.11899439247402, rel=1e-6)
    # MuJoCo's info has no success, collision, pose: those figures are undefined.
    for key in ('success_rate', 'collision_rate', 'time_to_goal', 'path_ratio'):
        assert math.isnan(out[key])


def _trainer_returns(policy, rms, env, episodes, seed):
    """Run the reference trainer evaluation loop (mean action, clipped)."""
    dtype = next(policy.parameters()).dtype
    low, high = env.action_space.low, env.action_space.high
    returns = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        total, done = 0.0, False
        while not done:
            with torch.no_grad():
                a = policy.mean_action(torch.as_tensor(rms.normalize(obs), dtype=dtype)
                                       .unsqueeze(0))[0].numpy()
            obs, r, terminated, truncated, _ = env.step(np.clip(a, low, high))
            total += float(r)
            done = terminated or truncated
        returns.append(total)
    return returns


#: The physics step the reference numbers were computed at (1/120 s; the default is 1/60 s):
#: with it the loop gives them bit for bit.
PHYSICS_THEN = {'backend_kwargs': {'physics_timestep': 1.0 / 120.0}}


def test_the_ship_clis_numbers():
    policy = NumpyPolicy.load(str(PRETRAINED_DIR / 'obstacle_behavior.npz'))
    out = evaluate_policy(policy, 'logo_agent/BulletObstacle-v0', 10, 1000, PHYSICS_THEN)
    # Pinned, as above (the ship CLI's evaluation of the shipped censored behavior policy).
    assert (out['success_rate'], out['collision_rate']) == (0.3, 0.6)
    assert out['time_to_goal'] == pytest.approx(11.866666666666669, rel=1e-12)
    assert out['time_to_goal_p90'] == pytest.approx(12.260000000000002, rel=1e-12)
    assert out['path_length'] == pytest.approx(1.2220723775367404, rel=1e-12)


@pytest.mark.parametrize('actions, expect', [
    ('argmax', (0.3, 0.6, 11.866666666666669, 0.9763520055619813)),
    ('sample', (0.3, 0.7, 11.700000000000001, 1.0211491696171706)),
])
def test_the_pipelines_numbers(actions, expect):
    out = pipeline_evaluate(str(PRETRAINED_DIR / 'obstacle_behavior.npz'), 'obstacle', 10,
                            1000, actions, PHYSICS_THEN)
    # Pinned, as above; argmax agrees with the ship CLI's evaluation of the same episodes.
    got = (out['success_rate'], out['collision_rate'], out['time_to_goal'], out['path_ratio'])
    assert got == pytest.approx(expect, rel=1e-12)


@pytest.mark.parametrize('task, actions', [('obstacle', 'argmax'), ('obstacle', 'sample'),
                                           ('waypoint', 'sample')])
def test_episodes_side_by_side_give_the_rows_of_one_robot_after_another(task, actions):
    # 7 episodes on 3 robots of one PyBullet world: each robot takes the next episode when
    # its own ends, and the last robots idle while the others finish.
    env_id = f'logo_agent/Bullet{task.capitalize()}-v0'
    policy = NumpyPolicy.load(str(PRETRAINED_DIR / f'{task}_behavior.npz'))
    env = gymnasium.make(env_id, reward='sparse')
    try:
        alone = evaluate(policy, env, 7, 1000, actions=actions)
    finally:
        env.close()
    envs = InProcessEnvs(env_id, {'reward': 'sparse'}, 3)
    try:
        assert envs.shared_physics
        together = evaluate_side_by_side(policy, envs, 7, 1000, actions=actions)
        with pytest.raises(ValueError, match='at most one env per episode'):
            evaluate_side_by_side(policy, envs, 2, 1000)
    finally:
        envs.close()
    assert together == alone
    assert len({row['length'] for row in alone}) > 1  # episodes of different lengths


def test_sampled_episodes_repeat_with_their_seeds():
    policy = NumpyPolicy.load(str(PRETRAINED_DIR / 'waypoint_behavior.npz'))
    env = gymnasium.make('logo_agent/KinematicWaypoint-v0')
    try:
        first = evaluate(policy, env, 3, 20, actions='sample')
        again = evaluate(policy, env, 3, 20, actions='sample')
        argmax = evaluate(policy, env, 3, 20)
    finally:
        env.close()
    assert first == again
    assert first != argmax


def test_a_torch_policy_needs_its_normaliser_and_bad_actions_are_refused():
    policy, rms = policy_from_checkpoint(load_checkpoint(
        str(PRETRAINED_DIR / 'waypoint_behavior.pt')))
    env = gymnasium.make('logo_agent/KinematicWaypoint-v0')
    try:
        with pytest.raises(ValueError, match='needs its normaliser'):
            evaluate(policy, env, 1, 0)
        with pytest.raises(ValueError, match="'argmax' or 'sample'"):
            evaluate(policy, env, 1, 0, rms, actions='greedy')
    finally:
        env.close()


def test_summary_over_successful_episodes_only():
    rows = [{'return': 1.0, 'length': 10, 'success': True, 'collision': False,
             'time_to_goal': 2.0, 'path_length': 1.5, 'straight_line': 1.0},
            {'return': -1.0, 'length': 4, 'success': False, 'collision': True,
             'time_to_goal': None, 'path_length': 0.4, 'straight_line': 1.2}]
    out = summarize(rows)
    assert out['episodes'] == 2 and out['return'] == 0.0 and out['length'] == 7.0
    assert (out['success_rate'], out['collision_rate']) == (0.5, 0.5)
    assert (out['time_to_goal'], out['path_length'], out['path_ratio']) == (2.0, 1.5, 1.5)


def test_the_evaluation_worker_gives_the_rows_of_evaluating_here():
    policy, rms = policy_from_checkpoint(load_checkpoint(
        str(PRETRAINED_DIR / 'waypoint_behavior.pt')))
    env = gymnasium.make('logo_agent/KinematicWaypoint-v0', reward='dense')
    worker = EvaluationWorker('logo_agent/KinematicWaypoint-v0', {'reward': 'dense'})
    try:
        first = worker.submit(policy, rms, 4, 1000)
        sampled = worker.submit(policy, rms, 3, 50, actions='sample')
        with torch.no_grad():  # the worker evaluates the copy taken at submit
            for p in policy.parameters():
                p.mul_(-1.0)
        changed = worker.submit(policy, rms, 4, 1000)
        dropped = worker.submit(policy, rms, 2, 9)
        last = worker.submit(policy, rms, 2, 9)
        rows, seconds = worker.result(first)
        assert seconds > 0
        sampled_rows, _ = worker.result(sampled)
        changed_rows, _ = worker.result(changed)
        last_rows, _ = worker.result(last)  # the job before it is read and dropped
        with pytest.raises(ValueError, match=f'job {dropped} is not in flight'):
            worker.result(dropped)
        assert changed_rows == evaluate(policy, env, 4, 1000, rms)
        assert last_rows == evaluate(policy, env, 2, 9, rms)
        with torch.no_grad():
            for p in policy.parameters():
                p.mul_(-1.0)
        assert rows == evaluate(policy, env, 4, 1000, rms)
        assert sampled_rows == evaluate(policy, env, 3, 50, rms, actions='sample')
        assert rows != changed_rows
        assert summarize(rows)['success_rate'] > 0.0
    finally:
        worker.close()
        env.close()
