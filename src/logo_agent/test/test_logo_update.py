"""LOGO's and the baselines' updates: what enters each step, signs, the normaliser, delta_k."""
import copy
import dataclasses
import os

import gymnasium
from logo_agent.algo import logo as logo_module
from logo_agent.algo.guidance import DeltaSchedule
from logo_agent.algo.logo import Batch, Collected, Learner, logo_iteration
from logo_agent.algo.trpo import flat_params
from logo_agent.core.config import AlgoConfig, ExperimentConfig, from_dict, GuidanceConfig
from logo_agent.core.policies import RunningMeanStd
from logo_agent.training.trainer import Trainer
import numpy as np
import pytest
import torch


def random_batch(learner, t=32, n=4, seed=0, actions=None):
    rng = np.random.default_rng(seed)
    raw = rng.normal(size=(t, n, learner.obs_rms.dim))
    obs = torch.as_tensor(learner.obs_rms.normalize(raw), dtype=learner.dtype)
    with torch.no_grad():
        if actions is None:
            actions = learner.policy.sample(obs)
        flat = actions.reshape(t * n, *actions.shape[2:])
        logp = learner.policy.log_prob(obs.reshape(t * n, -1), flat).reshape(t, n)
    term = torch.as_tensor(rng.random((t, n)) < 0.05)
    return Batch(obs, torch.roll(obs, -1, 0), raw, actions, logp,
                 torch.zeros(t, n, dtype=learner.dtype), term,
                 torch.zeros(t, n, dtype=torch.bool))


def demo_learner(algo='logo', projection=None, obs_dim=5, discrete=False, demos=None, **algo_kw):
    guidance = GuidanceConfig(type='demonstrations', path='unused.npz', projection=projection,
                              **algo_kw.pop('guidance', {}))
    if demos is None:
        rng = np.random.default_rng(1)
        dim = obs_dim if projection is None else len(projection)
        demos = (rng.normal(size=(64, dim)), rng.normal(size=(64, 2)))
    return Learner(obs_dim, 4 if discrete else 2, discrete,
                   AlgoConfig(name=algo, hidden=(16, 16), dtype='float64', **algo_kw), guidance,
                   RunningMeanStd(obs_dim), demonstrations=demos)


def test_censored_discriminator_ignores_the_hidden_columns():
    torch.manual_seed(0)
    learner = demo_learner(projection=[1, 3])
    batch = random_batch(learner)
    hidden = batch.obs.clone()
    hidden[..., [0, 2, 4]] = torch.randn_like(hidden[..., [0, 2, 4]]) * 3.0
    other = copy.deepcopy(learner)
    learner.train_discriminator(batch)
    other.train_discriminator(batch._replace(obs=hidden))
    for p, q in zip(learner.discriminator.parameters(), other.discriminator.parameters()):
        assert torch.equal(p, q)
    cost = learner.cost(batch)
    assert torch.equal(cost, learner.cost(batch._replace(obs=hidden)))
    seen = batch.obs.clone()
    seen[..., 3] += 1.0
    assert not torch.allclose(cost, learner.cost(batch._replace(obs=seen)))


def test_reused_guidance_step_weights_by_the_collecting_policy(monkeypatch):
    torch.manual_seed(1)
    learner = demo_learner(normalize_obs=False)
    batch = random_batch(learner)
    batch = batch._replace(rewards=torch.randn_like(batch.rewards))
    calls = []
    real = logo_module.trust_region_step

    def spy(policy, obs, actions, advantages, max_kl, sample_log_probs=None, **kw):
        with torch.no_grad():
            current = policy.log_prob(obs, actions)
        calls.append((max_kl, sample_log_probs.clone(), current))
        return real(policy, obs, actions, advantages, max_kl, sample_log_probs, **kw)

    monkeypatch.setattr(logo_module, 'trust_region_step', spy)
    result = logo_iteration(learner, lambda: Collected(batch, []), delta_k=0.1)
    assert result.stats['improve_accepted'] == 1.0
    (kl_1, weights_1, cur_1), (kl_2, weights_2, cur_2) = calls
    assert (kl_1, kl_2) == (learner.algo.max_kl, 0.1)
    pi_k = batch.flat(batch.log_probs)
    assert torch.equal(weights_1, pi_k) and torch.allclose(cur_1, pi_k)
    # The guidance step runs at pi_{k+1/2} but weights the reused samples by pi_k.
    assert torch.equal(weights_2, pi_k)
    assert not torch.allclose(cur_2, pi_k)


@pytest.mark.parametrize('algo', ['gail', 'pofd'])
def test_discriminator_reward_pulls_the_policy_towards_the_demonstrated_action(algo):
    torch.manual_seed(2)
    rng = np.random.default_rng(2)
    demos = (rng.normal(size=(256, 3)), np.zeros(256, dtype=np.int64))  # always action 0
    learner = demo_learner(algo, obs_dim=3, discrete=True, demos=demos, normalize_obs=False,
                           guidance={'discriminator_updates': 200, 'discriminator_lr': 1e-2})
    batch = random_batch(learner, t=64)
    obs = batch.flat(batch.obs)
    with torch.no_grad():
        before = learner.policy.distribution(obs).probs[:, 0].mean().item()
    stats = learner.update(batch)
    with torch.no_grad():
        after = learner.policy.distribution(obs).probs[:, 0].mean().item()
    assert stats['discriminator_accuracy'] > 0.7
    assert stats['improve_accepted'] == 1.0
    assert after > before + 0.02


@pytest.mark.parametrize('algo', ['logo', 'trpo', 'gail'])
def test_every_iteration_reports_the_entropy_of_the_policy_that_collected_it(algo):
    torch.manual_seed(4)
    rng = np.random.default_rng(4)
    demos = (rng.normal(size=(64, 3)), rng.integers(0, 4, size=64))
    learner = demo_learner(algo, obs_dim=3, discrete=True, demos=demos, normalize_obs=False)
    with torch.no_grad():  # a policy far from uniform, whose entropy varies with the state
        learner.policy.net[-1].weight.mul_(300.0)
    batch = random_batch(learner, t=512)
    obs = batch.flat(batch.obs)
    with torch.no_grad():
        exact = float(learner.policy.distribution(obs).entropy().mean())
    stats = learner.update(batch)
    # The estimate is -log pi_k(a|s) of the sampled actions, before this iteration's steps
    # changed pi.
    assert 0.3 < exact < np.log(4) - 0.3
    assert abs(stats['policy_entropy'] - exact) < 0.05
    with torch.no_grad():
        after = float(learner.policy.distribution(obs).entropy().mean())
    assert stats['policy_entropy'] != pytest.approx(after, abs=1e-9)


def test_pofd_adds_the_environment_reward():
    torch.manual_seed(3)
    rng = np.random.default_rng(3)
    demos = (rng.normal(size=(64, 3)), np.zeros(64, dtype=np.int64))
    learner = demo_learner('pofd', obs_dim=3, discrete=True, demos=demos, normalize_obs=False,
                           pofd_lambda=1e-6)
    batch = random_batch(learner, t=64)
    batch = batch._replace(rewards=(batch.actions == 2).to(learner.dtype))  # +1 for action 2
    obs = batch.flat(batch.obs)
    with torch.no_grad():
        before = learner.policy.distribution(obs).probs[:, 2].mean().item()
    learner.update(batch)
    with torch.no_grad():
        after = learner.policy.distribution(obs).probs[:, 2].mean().item()
    assert after > before + 0.02


def test_refreshing_the_normaliser_changes_no_network_on_raw_observations():
    torch.manual_seed(4)
    learner = demo_learner(projection=[0, 2], normalize_obs=True)
    with torch.no_grad():
        for net in (learner.policy.net, learner.value_reward.net, learner.discriminator.net):
            for p in net.parameters():
                p.add_(0.3 * torch.randn_like(p))
    rng = np.random.default_rng(4)
    learner.obs_rms.update(rng.normal(0.5, 2.0, size=(100, 5)))
    raw = rng.normal(1.0, 1.5, size=(40, 5))
    actions = torch.randn(40, 2, dtype=torch.float64)

    def outputs():
        x = torch.as_tensor(learner.obs_rms.normalize(raw))
        with torch.no_grad():
            return (learner.policy.log_prob(x, actions), learner.value_reward(x),
                    learner.discriminator.logits(learner.projection(x), actions))

    before = outputs()
    batch = random_batch(learner, t=16, n=2, seed=5)
    batch = batch._replace(raw_obs=batch.raw_obs * 3.0 - 2.0)  # statistics move a lot
    mean = learner.obs_rms.mean.copy()
    renormalised = learner.refresh_normalizer(batch)
    assert not np.allclose(mean, learner.obs_rms.mean)
    for b, a in zip(before, outputs()):
        torch.testing.assert_close(a, b, rtol=1e-9, atol=1e-9)
    torch.testing.assert_close(renormalised.obs, torch.as_tensor(
        learner.obs_rms.normalize(batch.raw_obs)))


def test_delta_schedule_k_delta_minus_one_is_constant_and_the_floor_is_exclusive():
    const = DeltaSchedule(delta_0=0.2, alpha=0.5, k_delta=-1)
    assert [const.step(r) for r in [1.0, 2.0, 3.0, 4.0, 5.0]] == [0.2] * 5
    # 0.2 -> 0.1 -> 0.05 (= floor: guidance stops, as the authors' "guide while > floor").
    sched = DeltaSchedule(delta_0=0.2, alpha=0.5, k_delta=0, floor=0.05, window=10)
    assert [sched.step(r) for r in [1.0, 2.0, 3.0, 4.0]] == [0.2, 0.1, 0.0, 0.0]


class FixedLengthEnv(gymnasium.Env):
    """Episodes of exactly 7 steps, reward 1 per step; 2-d observation, 1-d action."""

    observation_space = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float64)
    action_space = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.np_random.uniform(-1, 1, 2), {}

    def step(self, action):
        self.t += 1
        return self.np_random.uniform(-1, 1, 2), 1.0, False, self.t >= 7, {}


gymnasium.register('test_logo_update/FixedLength-v0', entry_point=FixedLengthEnv)


def tiny_trainer(tmp_path, algorithm, guidance, env_id='test_logo_update/FixedLength-v0',
                 normalize_obs=False, **train):
    cfg = from_dict(ExperimentConfig, {
        'env': {'id': env_id, 'num_envs': 2},
        'algorithm': {'name': algorithm, 'hidden': [8, 8], 'bc_epochs': 2,
                      'normalize_obs': normalize_obs},
        'guidance': guidance,
        'train': dict({'iterations': 4, 'batch_size': 20, 'eval_episodes': 1,
                       'progress': False, 'tensorboard': False, 'plot': False}, **train)})
    return Trainer(cfg, str(tmp_path / algorithm))


def test_every_batch_counts_only_episodes_of_its_own_policy(tmp_path):
    trainer = tiny_trainer(tmp_path, 'trpo', {'type': 'none'})
    try:
        # 10 steps per env, 7-step episodes: each batch starts fresh episodes, so every env
        # ends one inside it and one the batch cut, which runs on to its end (4 more steps
        # per env); continued episodes would end 1, 1, 2, 1... per env.
        rows = [trainer.iterate() for _ in range(4)]
    finally:
        trainer.close()
    assert [r['train_episodes'] for r in rows] == [4, 4, 4, 4]
    assert all(r['train_return'] == 7.0 for r in rows)
    assert [r['env_steps'] for r in rows] == [20, 40, 60, 80]  # the finishing steps: apart
    assert all(r['finish_steps'] == 2 * 16 for r in rows)     # one chunk of 16 per env


class ShortLongEnv(gymnasium.Env):
    """Episodes of 3 and 9 steps in turn, reward 1 per step (the return is the length)."""

    observation_space = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float64)
    action_space = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)
    length = 9

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        self.length = 3 if seed is not None or self.length == 9 else 9
        return np.zeros(2), {}

    def step(self, action):
        self.t += 1
        return np.zeros(2), 1.0, False, self.t >= self.length, {}


gymnasium.register('test_logo_update/ShortLong-v0', entry_point=ShortLongEnv)


@pytest.mark.parametrize('finish, episodes, mean', [(True, 4, 6.0), (False, 2, 3.0)])
def test_every_started_episode_counts_so_short_ones_do_not_weigh_more(
        tmp_path, finish, episodes, mean):
    # 10 steps per env: a 3-step episode ends inside the batch, the 9-step one after it is
    # cut at step 10. Counting only the episodes that ended gives 3; both, finished, 6.
    trainer = tiny_trainer(tmp_path, 'trpo', {'type': 'none'},
                           env_id='test_logo_update/ShortLong-v0', finish_episodes=finish)
    try:  # delta_k is decided on the same returns (logo_iteration: Collected.episode_returns)
        row = trainer.iterate()
    finally:
        trainer.close()
    assert (row['train_episodes'], row['train_return']) == (episodes, mean)
    assert row['env_steps'] == 20


@pytest.mark.parametrize('algorithm', ['bc', 'bc_trpo'])
def test_behavior_cloned_policy_keeps_the_demonstrations_statistics(tmp_path, algorithm):
    rng = np.random.default_rng(6)
    demos = tmp_path / 'demos.npz'
    np.savez(demos, observations=rng.normal(0.3, 0.2, size=(200, 2)),
             actions=rng.uniform(-1, 1, size=(200, 1)))
    trainer = tiny_trainer(tmp_path, algorithm, {'type': 'demonstrations', 'path': str(demos)},
                           normalize_obs=True)
    try:
        expected = RunningMeanStd(2)
        expected.update(np.load(demos)['observations'])
        probe = torch.as_tensor(rng.normal(size=(5, 2)))
        for _ in range(3):
            trainer.iterate()
            np.testing.assert_allclose(trainer.obs_rms.mean, expected.mean)
            np.testing.assert_allclose(trainer.obs_rms.var, expected.var)
        if algorithm == 'bc':  # no update: the same function of the raw observation
            x = torch.as_tensor(trainer.obs_rms.normalize(probe.numpy()),
                                dtype=trainer.learner.dtype)
            before = trainer.learner.policy.mean_action(x)
            trainer.iterate()
            assert torch.equal(before, trainer.learner.policy.mean_action(x))
    finally:
        trainer.close()
    assert os.path.isfile(tmp_path / algorithm / 'metrics.csv')
    assert flat_params(trainer.learner.policy).isfinite().all()


def test_discriminator_sees_policy_actions_clipped_to_the_action_space():
    torch.manual_seed(7)
    learner = demo_learner()
    learner.action_bounds = (np.full(2, -1.0), np.full(2, 1.0))
    batch = random_batch(learner)
    actions = batch.actions.clone()
    actions[0, 0] = torch.tensor([1.5, -2.0], dtype=actions.dtype)
    further = actions.clone()
    further[0, 0] = torch.tensor([9.0, -7.0], dtype=actions.dtype)
    cost = learner.cost(batch._replace(actions=actions))
    assert torch.equal(cost, learner.cost(batch._replace(actions=further)))
    inside = actions.clone()
    inside[0, 0] = torch.tensor([0.5, -0.5], dtype=actions.dtype)
    assert cost[0, 0] != learner.cost(batch._replace(actions=inside))[0, 0]


def test_fresh_guidance_step_runs_on_the_second_batch_of_pi_half(monkeypatch):
    torch.manual_seed(8)
    learner = demo_learner(guidance={'batch': 'fresh'})
    first = random_batch(learner, seed=0)
    first = first._replace(rewards=torch.randn_like(first.rewards))
    batches = iter([Collected(first, [1.0]), None])
    seen = {}

    def collect():
        data = next(batches)
        if data is None:  # Algorithm 1 line 13: samples of pi_{k+1/2}, after the first step
            seen['policy'] = flat_params(learner.policy).clone()
            data = Collected(random_batch(learner, seed=1), [])
            seen['batch'] = data.batch
        return data

    calls = []
    real = logo_module.trust_region_step

    def spy(policy, obs, actions, advantages, max_kl, sample_log_probs=None, **kw):
        calls.append((flat_params(policy).clone(), obs.clone(), sample_log_probs.clone()))
        return real(policy, obs, actions, advantages, max_kl, sample_log_probs, **kw)

    monkeypatch.setattr(logo_module, 'trust_region_step', spy)
    result = logo_iteration(learner, collect, delta_k=0.05)
    assert len(result.batches) == 2 and result.train_episodes == 1
    (theta_k, obs_1, _), (theta_half, obs_2, weights_2) = calls
    fresh = seen['batch']
    assert torch.equal(theta_half, seen['policy']) and not torch.equal(theta_half, theta_k)
    assert torch.equal(obs_1, first.flat(first.obs)) and torch.equal(obs_2, fresh.flat(fresh.obs))
    assert torch.equal(weights_2, fresh.flat(fresh.log_probs))


@pytest.mark.parametrize('algo', ['logo', 'gail'])
def test_value_fits_on_their_own_threads_change_no_number(algo):
    torch.manual_seed(3)
    serial = demo_learner(algo=algo, overlap_value_fits=False)
    batch = random_batch(serial)
    batch = batch._replace(rewards=torch.randn_like(batch.rewards))
    overlapped = copy.deepcopy(serial)
    overlapped.algo = dataclasses.replace(serial.algo, overlap_value_fits=True)
    iteration = logo_iteration if algo == 'logo' else logo_module.gail_iteration
    results = [iteration(learner, lambda: Collected(batch, [1.0]), delta_k=0.05)
               for learner in (serial, overlapped)]
    for net in ('policy', 'value_reward', 'value_cost'):
        for p, q in zip(getattr(serial, net).parameters(),
                        getattr(overlapped, net).parameters()):
            assert torch.equal(p, q), net
    keys = {'value_loss', 'cost_value_loss'} if algo == 'logo' else {'value_loss'}
    for key in keys:
        assert results[0].stats[key] == results[1].stats[key]
    assert not torch.equal(flat_params(serial.value_reward),
                           flat_params(demo_learner(algo=algo).value_reward))


def test_an_error_in_a_value_fit_thread_reaches_the_caller(monkeypatch):
    from logo_agent.algo import trpo

    def broken(*args, **kwargs):
        raise FloatingPointError('planted')

    monkeypatch.setattr(trpo, 'fit_value', broken)
    learner = demo_learner(overlap_value_fits=True)
    batch = random_batch(learner)
    with pytest.raises(FloatingPointError, match='planted'):
        logo_iteration(learner, lambda: Collected(batch, [1.0]), delta_k=0.05)


@pytest.mark.parametrize('batch_kind', ['reuse', 'fresh'])
def test_v_c_is_fitted_beside_both_steps_when_the_batch_is_reused(monkeypatch, batch_kind):
    """V_C's fit starts before the improvement step on a reused batch, after it on a fresh one.

    V_C's returns need nothing from the improvement step; a fresh batch exists only once
    pi_{k+1/2} has collected it.
    """
    from logo_agent.algo import trpo
    torch.manual_seed(9)
    learner = demo_learner(guidance={'batch': batch_kind})
    first = random_batch(learner, seed=0)
    first = first._replace(rewards=torch.randn_like(first.rewards))
    batches = iter([Collected(first, [1.0]), Collected(random_batch(learner, seed=1), [])])
    events = []
    real_step, real_start = logo_module.trust_region_step, trpo.ValueFits.start

    def step(*args, **kw):
        events.append('step')
        return real_step(*args, **kw)

    def start(self, key, *args):
        events.append(key)
        return real_start(self, key, *args)

    monkeypatch.setattr(logo_module, 'trust_region_step', step)
    monkeypatch.setattr(trpo.ValueFits, 'start', start)
    logo_iteration(learner, lambda: next(batches), delta_k=0.05)
    if batch_kind == 'reuse':
        assert events == ['value_loss', 'cost_value_loss', 'step', 'step']
    else:
        assert events == ['value_loss', 'step', 'cost_value_loss', 'step']


def test_the_fisher_stride_takes_every_kth_time_step_of_every_env(monkeypatch):
    torch.manual_seed(10)
    learner = demo_learner(fisher_stride=3)
    batch = random_batch(learner, t=10, n=4)
    batch = batch._replace(rewards=torch.randn_like(batch.rewards))
    seen = []
    real = logo_module.trust_region_step

    def spy(policy, obs, *args, fisher_obs=None, **kw):
        seen.append((obs.clone(), fisher_obs.clone()))
        return real(policy, obs, *args, fisher_obs=fisher_obs, **kw)

    monkeypatch.setattr(logo_module, 'trust_region_step', spy)
    logo_iteration(learner, lambda: Collected(batch, [1.0]), delta_k=0.05)
    assert len(seen) == 2
    rows = batch.obs[[0, 3, 6, 9]]  # time steps 0, 3, 6, 9 of all 4 envs
    for obs, fisher_obs in seen:
        assert torch.equal(obs, batch.flat(batch.obs))
        assert torch.equal(fisher_obs, rows.reshape(16, -1))
