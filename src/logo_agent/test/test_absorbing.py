"""The discriminator's absorbing states (DAC): what B learns of them, and how they enter C."""
import math

from demo_recorder.reader import Dataset
from logo_agent.algo.guidance import Discriminator, policy_absorbing_scale
from logo_agent.algo.logo import _episode_outcomes, Batch, Learner
from logo_agent.core.config import (
    AlgoConfig, ConfigError, EnvConfig, ExperimentConfig, GuidanceConfig, TrainConfig,
)
from logo_agent.core.demos import (
    _drop_episodes_starting_at_goal, _goal_episode_terminals, _reached_episodes,
    DemonstrationError, episode_ends, load_demonstration_set, TERMINAL_SUCCESS,
)
from logo_agent.core.policies import RunningMeanStd
from logo_agent.tasks import load_task
from logo_agent.training.trainer import Trainer
import numpy as np
import pytest
import torch


def learner(terminals, gamma=0.99, normalize_obs=False, obs_dim=3, seed=0):
    rng = np.random.default_rng(seed)
    demos = (rng.normal(size=(len(terminals), obs_dim)), rng.integers(0, 4, len(terminals)),
             np.asarray(terminals, dtype=np.int8))
    torch.manual_seed(seed)
    return Learner(obs_dim, 4, True,
                   AlgoConfig(name='logo', hidden=(16, 16), dtype='float64', gamma=gamma,
                              normalize_obs=normalize_obs),
                   GuidanceConfig(type='demonstrations', path='unused.npz',
                                  discriminator_cost='neg_log_b', discriminator_updates=200,
                                  discriminator_lr=1e-2),
                   RunningMeanStd(obs_dim), demonstrations=demos)


def batch_with(learner, terminated, succeeded=None, seed=1):
    t, n = terminated.shape
    rng = np.random.default_rng(seed)
    raw = rng.normal(size=(t, n, learner.obs_rms.dim))
    obs = torch.as_tensor(learner.obs_rms.normalize(raw))
    actions = torch.as_tensor(rng.integers(0, 4, (t, n)))
    with torch.no_grad():
        logp = learner.policy.log_prob(obs.reshape(t * n, -1), actions.reshape(-1)).reshape(t, n)
    return Batch(obs, torch.roll(obs, -1, 0), raw, actions, logp,
                 torch.zeros(t, n, dtype=torch.float64), torch.as_tensor(terminated),
                 torch.zeros(t, n, dtype=torch.bool),
                 None if succeeded is None else torch.as_tensor(succeeded))


def test_b_learns_each_absorbing_state_from_how_often_each_side_ends_there():
    # The demonstrations end an episode at the goal every 8 samples; the policy's batch ends
    # 8 of its 64 samples elsewhere and never at a goal.
    ends = np.zeros(64, dtype=np.int8)
    ends[7::8] = TERMINAL_SUCCESS
    ln = learner(ends)
    assert ln.demo_absorbing == (8, 0, 8) and ln.discriminator.absorbing
    terminated = np.zeros((16, 4), dtype=bool)
    terminated[0] = terminated[8] = True
    for _ in range(3):
        ln.train_discriminator(batch_with(ln, terminated, np.zeros_like(terminated)))
    success, other = ln.discriminator.absorbing_costs('neg_log_b')
    # s_a+ is pure demonstration: B -> 1, C = -log B -> 0; s_a- pure policy: C large.
    assert success < 0.05 and other > 3.0
    # Mixed: one of the demonstrations' 8 episodes (64 samples) ends elsewhere, all 8 of
    # the policy's (64 samples, the same pace): the BCE optimum is B*(s_a-) = p_d / (p_d +
    # p_p), each side's share of its samples, absorbing ones included.
    ln = learner(ends, seed=2)
    ln.demo_absorbing = (0, 1, 8)
    for _ in range(3):
        ln.train_discriminator(batch_with(ln, terminated, np.zeros_like(terminated)))
    p_d, p_p = 1 / 65, 8 / 72
    expected = -math.log(p_d / (p_d + p_p))
    assert abs(ln.discriminator.absorbing_costs('neg_log_b')[1] - expected) < 0.1


def test_a_policy_that_reaches_the_goal_sooner_does_not_make_the_goal_policy_like():
    # Both sides end every episode at the goal, the demonstrators after 20 samples, the
    # policy after 4. One absorbing sample per episode would make s_a+ policy-like (B* =
    # 1/21 / (1/21 + 1/5) = 0.19, C = 1.65 for ever after the goal, more than the ~0.69 of
    # an undecided B), so reaching the goal early would cost. Counted at the
    # demonstrators' pace, both sides end all their episodes there: C(s_a+) = log 2.
    ends = np.zeros(200, dtype=np.int8)
    ends[19::20] = TERMINAL_SUCCESS
    ln = learner(ends, seed=3)
    terminated = np.zeros((16, 4), dtype=bool)
    terminated[3::4] = True
    for _ in range(3):
        ln.train_discriminator(batch_with(ln, terminated, terminated.copy()))
    success, _ = ln.discriminator.absorbing_costs('neg_log_b')
    assert abs(success - math.log(2.0)) < 0.1


def test_a_slower_policy_still_learns_that_the_demonstrators_end_sooner():
    # Every demonstration reaches its goal after 20 samples; in 320 samples the policy
    # reaches it once and times out 3 times (truncated, not terminated): 4 episodes of 80.
    # Slower than the demonstrators, its absorbing sample keeps weight 1: B*(s_a+) =
    # p_d / (p_d + p_p) with p_d = 10 / 210, p_p = 1 / 321.
    ends = np.zeros(200, dtype=np.int8)
    ends[19::20] = TERMINAL_SUCCESS
    ln = learner(ends, seed=4)
    terminated = np.zeros((80, 4), dtype=bool)
    terminated[79, 0] = True
    truncated = np.zeros((80, 4), dtype=bool)
    truncated[70, 1:] = True  # the time limit, before the batch's cut
    batch = batch_with(ln, terminated, terminated.copy())
    batch = batch._replace(truncated=torch.as_tensor(truncated))
    assert _episode_outcomes(batch) == (1, 0, 4)
    # The rollout's cut marks the running episodes truncated at the last step: not an end.
    cut = truncated.copy()
    cut[-1] = True
    assert _episode_outcomes(batch._replace(truncated=torch.as_tensor(cut))) == (1, 0, 4)
    assert policy_absorbing_scale((10, 0, 10), 200, (1, 0, 4), 320) == 1.0
    assert policy_absorbing_scale((10, 0, 10), 200, (1, 0, 20), 320) == pytest.approx(0.8)
    for _ in range(3):
        ln.train_discriminator(batch)
    success, _ = ln.discriminator.absorbing_costs('neg_log_b')
    p_d, p_p = 10 / 210, 1 / 321
    assert abs(success - (-math.log(p_d / (p_d + p_p)))) < 0.1


def test_a_terminated_step_pays_its_absorbing_states_cost_for_ever():
    ends = np.zeros(40, dtype=np.int8)
    ends[9::10] = TERMINAL_SUCCESS
    ln = learner(ends, gamma=0.9)
    terminated = np.zeros((6, 2), dtype=bool)
    terminated[2, 0] = terminated[5, 1] = terminated[3, 1] = True
    succeeded = np.zeros_like(terminated)
    succeeded[2, 0] = True
    batch = batch_with(ln, terminated, succeeded)
    c_success, c_other = ln.discriminator.absorbing_costs('neg_log_b')
    extra = ln.cost(batch) - ln.discriminator.cost(
        *ln.discriminator_inputs(batch), 'neg_log_b').reshape(6, 2)
    expected = torch.zeros(6, 2, dtype=torch.float64)
    expected[2, 0] = 0.9 / (1 - 0.9) * c_success
    expected[5, 1] = expected[3, 1] = 0.9 / (1 - 0.9) * c_other
    torch.testing.assert_close(extra, expected)
    assert c_success > 0.0 and c_other > 0.0  # -log B > 0: a real cost, not zero
    # An env that reports no success (MuJoCo): every termination is s_a-.
    extra = ln.cost(batch._replace(succeeded=None)) - ln.discriminator.cost(
        *ln.discriminator_inputs(batch), 'neg_log_b').reshape(6, 2)
    assert extra[2, 0].item() == pytest.approx(0.9 / (1 - 0.9) * c_other)


def test_refreshing_the_normaliser_keeps_the_absorbing_state_in_place():
    ends = np.zeros(32, dtype=np.int8)
    ends[-1] = TERMINAL_SUCCESS
    ln = learner(ends, normalize_obs=True)
    with torch.no_grad():
        for p in ln.discriminator.net.parameters():
            p.add_(0.3 * torch.randn_like(p))
    before = ln.discriminator.absorbing_logits()
    batch = batch_with(ln, np.zeros((16, 4), dtype=bool))
    batch = batch._replace(raw_obs=batch.raw_obs * 3.0 + 2.0)
    ln.refresh_normalizer(batch)
    assert not np.allclose(ln.obs_rms.mean, 0.0)
    torch.testing.assert_close(ln.discriminator.absorbing_logits(), before, rtol=0, atol=1e-9)


def test_without_the_absorbing_state_the_discriminator_has_no_extra_input():
    d = Discriminator(3, 4, True)
    assert d.net[0].in_features == 7
    with pytest.raises(RuntimeError):
        d.absorbing_logits()
    assert Discriminator(3, 4, True, absorbing=True).net[0].in_features == 9


def test_episode_ends_and_npz_terminals(tmp_path):
    np.testing.assert_array_equal(episode_ends(np.array([0, 0, 1, 1, 1, 4])),
                                  [False, True, False, False, True, True])
    path = tmp_path / 'd.npz'
    np.savez(path, observations=np.zeros((5, 2)), actions=np.zeros(5, dtype=int),
             terminals=np.array([0, 1, 0, 0, 2]))
    np.testing.assert_array_equal(load_demonstration_set(str(path)).terminals, [0, 1, 0, 0, 2])
    np.savez(path, observations=np.zeros((5, 2)), actions=np.zeros(5, dtype=int),
             terminals=np.array([False, True, False, False, True]))  # bool: outcome unknown
    np.testing.assert_array_equal(load_demonstration_set(str(path)).terminals, [0, 2, 0, 0, 2])
    np.savez(path, observations=np.zeros((5, 2)), actions=np.zeros(5, dtype=int),
             terminals=np.array([0, 1]))
    with pytest.raises(ValueError, match='5 observations but 2 terminals'):
        load_demonstration_set(str(path))
    np.savez(path, observations=np.zeros((5, 2)), actions=np.zeros(5, dtype=int),
             terminals=np.array([0, 1, 0, 0, 7]))
    with pytest.raises(ValueError, match='terminals must be bool or the codes'):
        load_demonstration_set(str(path))


def test_demonstrations_without_episode_ends_are_refused_in_one_line(tmp_path):
    path = tmp_path / 'd.npz'
    np.savez(path, observations=np.zeros((5, 4)), actions=np.zeros((5, 1)))
    cfg = ExperimentConfig(
        env=EnvConfig(id='InvertedPendulum-v5'),
        algorithm=AlgoConfig(name='gail'),
        guidance=GuidanceConfig(type='demonstrations', path=str(path)),
        train=TrainConfig(iterations=1, progress=False, tensorboard=False, plot=False))
    with pytest.raises(ConfigError) as info:
        Trainer(cfg, str(tmp_path / 'run'))
    message = str(info.value)
    assert '\n' not in message and 'guidance.absorbing' in message and 'terminals' in message


def test_a_goal_bag_episode_ends_at_its_goal_only_if_its_last_command_was_near_it():
    task = load_task('waypoint')
    g = task.config.boundary
    obs = np.array([[0.5, -0.5, 0.1], [0.02 / g, 0.04 / g, 0.0],     # episode 0: at the goal
                    [0.4, -0.4, 0.2], [0.3 / g, 0.0, 0.0],           # episode 1: 30 cm off
                    [0.4, -0.4, 0.2], [0.08 / g, 0.0, 0.0]])         # episode 2: 8 cm off
    data = Dataset(observations=obs, actions=np.zeros(6, dtype=np.int64),
                   episode_ids=np.array([0, 0, 1, 1, 2, 2]), commands=np.zeros((6, 2)),
                   times=np.arange(6.0))
    # 8 cm is beyond 5 cm + one period at 0.22 m/s (2.2 cm): not at the goal.
    # The others may have timed out (no termination) or collided: ended, no termination
    # known (3), which the absorbing states count as an episode that ended in neither.
    np.testing.assert_array_equal(_goal_episode_terminals(data, task, None), [0, 1, 0, 3, 0, 3])
    # Censored so that the offsets are not observed: nothing is known.
    np.testing.assert_array_equal(_goal_episode_terminals(data, task, [2]), [0] * 6)


def _goal_dataset(task):
    g = task.config.boundary
    obs = np.array([[0.5, -0.5, 0.1], [0.02 / g, 0.04 / g, 0.0],     # episode 0: reached
                    [0.4, -0.4, 0.2], [0.3 / g, 0.0, 0.0],           # episode 1: stopped short
                    [0.01 / g, 0.0, 0.0],                            # episode 2: a stop goal
                    [0.6, 0.2, 0.0], [0.0, 0.01 / g, 0.0]])          # episode 3: reached
    return Dataset(observations=obs, actions=np.arange(7, dtype=np.int64),
                   episode_ids=np.array([0, 0, 1, 1, 2, 3, 3]), commands=np.zeros((7, 2)),
                   times=np.arange(7.0))


def test_goal_episodes_that_start_at_their_goal_demonstrate_nothing_and_are_dropped():
    task = load_task('waypoint')
    data = _goal_dataset(task)
    codes = _goal_episode_terminals(data, task, None)
    np.testing.assert_array_equal(codes, [0, 1, 0, 3, 1, 0, 1])   # the stop goal "succeeds"
    kept, kept_codes = _drop_episodes_starting_at_goal(data, codes, task, None, 'bag')
    np.testing.assert_array_equal(kept.episode_ids, [0, 0, 1, 1, 3, 3])
    np.testing.assert_array_equal(kept.actions, [0, 1, 2, 3, 5, 6])
    np.testing.assert_array_equal(kept_codes, [0, 1, 0, 3, 0, 1])


def test_demo_episodes_reached_keeps_only_the_episodes_that_reached_their_goal():
    task = load_task('waypoint')
    data = _goal_dataset(task)
    codes = _goal_episode_terminals(data, task, None)
    kept, kept_codes = _reached_episodes(data, codes, 'bag')
    np.testing.assert_array_equal(kept.episode_ids, [0, 0, 2, 3, 3])
    np.testing.assert_array_equal(kept.actions, [0, 1, 4, 5, 6])
    np.testing.assert_array_equal(kept_codes, [0, 1, 1, 0, 1])
    none = np.zeros_like(codes)
    with pytest.raises(DemonstrationError, match='no goal episode reached its goal'):
        _reached_episodes(data, none, 'bag')


def test_demo_episodes_is_checked_and_reached_needs_episode_outcomes(tmp_path):
    with pytest.raises(ConfigError, match="guidance.demo_episodes: must be 'all' or 'reached'"):
        GuidanceConfig(type='demonstrations', path='x.npz', demo_episodes='best')
    path = tmp_path / 'demos.npz'
    np.savez(path, observations=np.zeros((4, 3)), actions=np.zeros(4, dtype=np.int64))
    cfg = ExperimentConfig(
        env=EnvConfig(id='logo_agent/KinematicWaypoint-v0', task='waypoint'),
        algorithm=AlgoConfig(name='logo'),
        guidance=GuidanceConfig(type='demonstrations', path=str(path),
                                demo_episodes='reached'),
        train=TrainConfig(iterations=1, progress=False, tensorboard=False, plot=False))
    with pytest.raises(ConfigError, match='demo_episodes reached needs the terminals codes'):
        Trainer(cfg, str(tmp_path / 'run'))


def test_demo_episodes_reached_keeps_the_npz_episodes_that_end_at_their_goal(tmp_path):
    # Four episodes (goal, timeout, other termination, goal) and an unended tail.
    obs = np.arange(12, dtype=float).reshape(12, 1)
    terminals = np.array([0, 1, 0, 0, 3, 2, 0, 0, 1, 0, 0, 0])
    path = tmp_path / 'demos.npz'
    np.savez(path, observations=obs, actions=np.arange(12), terminals=terminals)
    demos = load_demonstration_set(str(path), episodes='reached')
    assert demos.observations[:, 0].tolist() == [0, 1, 6, 7, 8]
    assert demos.actions.tolist() == [0, 1, 6, 7, 8]
    assert demos.terminals.tolist() == [0, 1, 0, 0, 1]
    assert load_demonstration_set(str(path)).observations.shape[0] == 12
    np.savez(path, observations=obs[:6], actions=np.arange(6),
             terminals=np.array([0, 3, 0, 2, 0, 0]))
    with pytest.raises(DemonstrationError, match='no episode reached its goal'):
        load_demonstration_set(str(path), episodes='reached')
