"""LOGO guidance: C from a known pi_b, the discriminator, the projection, the delta_k schedule."""
import copy

from logo_agent.algo.guidance import (BehaviorPolicyCost, DeltaSchedule, Discriminator,
                                      Projection)
from logo_agent.algo.logo import Batch, Learner
from logo_agent.algo.trpo import flat_params
from logo_agent.core.config import AlgoConfig, GuidanceConfig
from logo_agent.core.policies import RunningMeanStd
import numpy as np
import pytest
import torch


def random_batch(learner, t=32, n=4, obs_dim=5, seed=0):
    rng = np.random.default_rng(seed)
    raw = rng.normal(size=(t, n, obs_dim))
    learner.obs_rms.update(raw.reshape(-1, obs_dim))
    obs = torch.as_tensor(learner.obs_rms.normalize(raw), dtype=learner.dtype)
    with torch.no_grad():
        actions = learner.policy.sample(obs)
        logp = learner.policy.log_prob(obs.reshape(t * n, -1),
                                       actions.reshape(t * n, *actions.shape[2:])).reshape(t, n)
    term = torch.as_tensor(rng.random((t, n)) < 0.05)
    return Batch(obs, torch.roll(obs, -1, 0), raw, actions, logp,
                 torch.as_tensor(rng.normal(size=(t, n)), dtype=learner.dtype), term,
                 torch.zeros(t, n, dtype=torch.bool))


@pytest.mark.parametrize('discrete', [True, False])
def test_behavior_equal_to_policy_gives_zero_cost_and_no_guidance_move(discrete):
    torch.manual_seed(0)
    guidance = GuidanceConfig(type='policy', checkpoint='unused.pt', delta_0=0.1)
    # normalize_obs false: a normaliser refresh re-expresses theta (same policy, new numbers).
    learner = Learner(5, 3, discrete, AlgoConfig(hidden=(16, 16), normalize_obs=False),
                      guidance, RunningMeanStd(5))
    batch = random_batch(learner)
    learner.behavior = BehaviorPolicyCost(copy.deepcopy(learner.policy),
                                          copy.deepcopy(learner.obs_rms), learner.projection)
    cost = learner.cost(batch)
    assert torch.allclose(cost, torch.zeros_like(cost), atol=1e-10)
    # The advantage of C is zero, so the guidance step cannot move theta. Zero task rewards
    # and zero value nets make the improvement step a no-op too.
    batch = batch._replace(rewards=torch.zeros_like(batch.rewards))
    with torch.no_grad():
        for p in list(learner.value_cost.parameters()) + list(
                learner.value_reward.parameters()):
            p.zero_()
    before = flat_params(learner.policy).clone()
    adv_c, _ = learner._advantages(batch, cost, learner.value_cost)
    assert torch.count_nonzero(adv_c) == 0
    stats = learner.update(batch, delta_k=0.1)
    assert stats['improve_accepted'] == 0.0 and stats['guide_accepted'] == 0.0
    assert torch.equal(flat_params(learner.policy), before)


def test_guidance_moves_policy_towards_behavior():
    torch.manual_seed(1)
    guidance = GuidanceConfig(type='policy', checkpoint='unused.pt', delta_0=0.05)
    learner = Learner(5, 4, True, AlgoConfig(hidden=(16, 16)), guidance, RunningMeanStd(5))
    batch = random_batch(learner, t=64)
    behavior = copy.deepcopy(learner.policy)
    with torch.no_grad():
        behavior.net[-1].bias.copy_(torch.tensor([3.0, 0.0, 0.0, 0.0]))  # pi_b prefers 0
    learner.behavior = BehaviorPolicyCost(behavior, copy.deepcopy(learner.obs_rms),
                                          learner.projection)
    obs = batch.flat(batch.obs)
    with torch.no_grad():
        before = learner.policy.distribution(obs).probs[:, 0].mean().item()
    batch = batch._replace(rewards=torch.zeros_like(batch.rewards))  # isolate guidance
    with torch.no_grad():
        for p in learner.value_reward.parameters():
            p.zero_()
    stats = learner.update(batch, delta_k=0.05)
    with torch.no_grad():
        after = learner.policy.distribution(obs).probs[:, 0].mean().item()
    assert stats['guide_accepted'] == 1.0
    assert stats['guide_kl'] <= 0.05 * 1.0001
    assert after > before + 0.05


def test_discriminator_separates_separable_data():
    torch.manual_seed(2)
    rng = np.random.default_rng(2)
    demo_obs = torch.as_tensor(rng.normal(1.5, 0.5, size=(400, 3)))
    pol_obs = torch.as_tensor(rng.normal(-1.5, 0.5, size=(400, 3)))
    demo_a = torch.as_tensor(rng.normal(0.5, 0.3, size=(400, 2)))
    pol_a = torch.as_tensor(rng.normal(-0.5, 0.3, size=(400, 2)))
    disc = Discriminator(3, 2, False, lr=3e-3).double()
    for _ in range(20):
        info = disc.train_step(demo_obs, demo_a, pol_obs, pol_a, updates=5)
    assert info['accuracy'] >= 0.95
    # C = -log B is small on demonstrations and large on the policy's samples.
    assert disc.cost(demo_obs, demo_a).mean() < 0.3 < disc.cost(pol_obs, pol_a).mean()


def test_projection_censors_observation():
    proj = Projection([0, 2], 4)
    x = np.arange(8.0).reshape(2, 4)
    np.testing.assert_array_equal(proj(x), [[0.0, 2.0], [4.0, 6.0]])
    assert torch.equal(proj(torch.as_tensor(x)), torch.tensor([[0.0, 2.0], [4.0, 6.0]],
                                                              dtype=torch.float64))
    with pytest.raises(ValueError, match='outside 0..3'):
        Projection([0, 7], 4)


def test_censored_discriminator_learner_uses_projected_inputs():
    torch.manual_seed(3)
    guidance = GuidanceConfig(type='demonstrations', path='unused.npz', projection=[0, 1])
    demos = (np.random.default_rng(0).normal(size=(50, 2)),
             np.random.default_rng(1).normal(size=(50, 3)))
    learner = Learner(5, 3, False, AlgoConfig(hidden=(16, 16)), guidance, RunningMeanStd(5),
                      demonstrations=demos)
    assert learner.discriminator.net[0].in_features == 2 + 3
    batch = random_batch(learner)
    stats = learner.update(batch, delta_k=0.01)
    assert 0.0 <= stats['discriminator_accuracy'] <= 1.0
    assert 'guide_kl' in stats


def test_delta_schedule_replays_return_sequence():
    sched = DeltaSchedule(delta_0=0.2, alpha=0.5, k_delta=2, floor=0.02, window=3)
    returns = [1.0, 2.0, 3.0, 4.0, 1.0, 5.0, 6.0, 7.0, 8.0, 9.0]
    expected = [
        0.2,    # k=0: warm-up
        0.2,    # k=1: warm-up
        0.2,    # k=2: k <= K_delta, 3 > mean(1, 2) but no decay yet
        0.1,    # k=3: 4 > mean(1, 2, 3) = 2
        0.1,    # k=4: 1 < mean(2, 3, 4)
        0.05,   # k=5: 5 > mean(3, 4, 1)
        0.025,  # k=6: 6 > mean(4, 1, 5)
        0.0,    # k=7: 0.0125 < floor 0.02: guidance stops
        0.0,
        0.0,
    ]
    got = [sched.step(r) for r in returns]
    np.testing.assert_allclose(got, expected)
    assert not sched.active
    # No finished episode (NaN): no decay check and nothing enters the window.
    s2 = DeltaSchedule(delta_0=1.0, alpha=0.5, k_delta=0, window=10)
    assert [s2.step(r) for r in [1.0, float('nan'), 2.0, 1.0]] == [1.0, 1.0, 0.5, 0.5]
    assert s2.history == [1.0, 2.0, 1.0]


def test_discriminator_cost_forms_and_signs():
    torch.manual_seed(4)
    disc = Discriminator(3, 2, True).double()
    with torch.no_grad():
        for p in disc.parameters():
            p.normal_()
    obs = torch.randn(100, 3, dtype=torch.float64)
    act = torch.randint(0, 2, (100,))
    x = disc.logits(obs, act).detach()
    b = torch.sigmoid(x)
    neg_log_b = disc.cost(obs, act, 'neg_log_b')
    log_1mb = disc.cost(obs, act, 'log_one_minus_b')
    torch.testing.assert_close(neg_log_b, -torch.log(b), rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(log_1mb, torch.log1p(-b), rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(log_1mb, torch.nn.functional.logsigmoid(-x))
    torch.testing.assert_close(disc.cost(obs, act, 'logit'), neg_log_b + log_1mb)
    assert (neg_log_b >= 0).all() and (log_1mb <= 0).all()
    # GAIL / POfD reward -C: the usual -log(1 - B) by default, log B with neg_log_b.
    torch.testing.assert_close(disc.gail_reward(obs, act), -torch.log1p(-b), rtol=1e-4,
                               atol=1e-6)
    torch.testing.assert_close(disc.gail_reward(obs, act, 'neg_log_b'), torch.log(b),
                               rtol=1e-4, atol=1e-6)
    with pytest.raises(ValueError, match='unknown'):
        disc.cost(obs, act, 'other')
