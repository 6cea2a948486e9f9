"""DAPG on the shared machinery: augmented natural gradient, weight schedule, no line search."""
from logo_agent.algo.logo import _normalize, Batch, Learner
from logo_agent.core.config import (AlgoConfig, ConfigError, ExperimentConfig, from_dict,
                                    GuidanceConfig)
from logo_agent.core.policies import RunningMeanStd
import numpy as np
import pytest
import torch


def random_batch(learner, t=64, n=4, seed=0):
    rng = np.random.default_rng(seed)
    obs = torch.as_tensor(rng.normal(size=(t, n, 3)))
    with torch.no_grad():
        actions = learner.policy.sample(obs)
        logp = learner.policy.log_prob(obs.reshape(t * n, 3), actions.reshape(-1)).reshape(t, n)
    return Batch(obs, torch.roll(obs, -1, 0), obs.numpy(), actions, logp,
                 torch.as_tensor(rng.normal(size=(t, n))),
                 torch.as_tensor(rng.random((t, n)) < 0.05), torch.zeros(t, n, dtype=torch.bool))


def dapg_learner(lambda_0=0.1, lambda_1=0.95, max_kl=0.01):
    rng = np.random.default_rng(0)
    demos = (rng.normal(size=(256, 3)), np.zeros(256, dtype=np.int64))  # always action 0
    return Learner(3, 4, True, AlgoConfig(name='dapg', hidden=(16, 16), dtype='float64',
                                          max_kl=max_kl, normalize_obs=False,
                                          dapg_lambda_0=lambda_0, dapg_lambda_1=lambda_1),
                   GuidanceConfig(type='demonstrations', path='unused.npz'), RunningMeanStd(3),
                   demonstrations=demos)


def test_dapg_weight_decays_geometrically_with_the_batch_max_advantage():
    torch.manual_seed(0)
    learner = dapg_learner(lambda_0=0.3, lambda_1=0.5)
    batch = random_batch(learner)
    for k in range(3):
        adv, _ = learner._advantages(batch, batch.rewards, learner.value_reward)
        stats = learner.update(batch)
        assert stats['dapg_weight'] == pytest.approx(0.3 * 0.5 ** k * _normalize(adv).max())
        assert learner.iterations_done == k + 1


def test_dapg_takes_the_full_normalised_step_towards_the_demonstrations():
    torch.manual_seed(1)
    demo_x = torch.as_tensor(np.random.default_rng(0).normal(size=(256, 3)))

    def p0(learner):
        with torch.no_grad():
            return learner.policy.distribution(demo_x).probs[:, 0].mean().item()

    for lambda_0, sign in ((50.0, 1), (0.0, 0)):
        learner = dapg_learner(lambda_0=lambda_0, max_kl=0.02)
        batch = random_batch(learner)
        before = p0(learner)
        stats = learner.update(batch)
        # No line search: the whole step sqrt(2 delta / g^T F^-1 g) F^-1 g, KL ~ delta.
        assert stats['improve_accepted'] == 1.0 and stats['improve_step_fraction'] == 1.0
        assert 0.5 * 0.02 < stats['improve_kl'] < 1.5 * 0.02
        if sign:  # a large demonstration weight dominates the noise advantage
            assert p0(learner) > before + 0.05


def test_dapg_refuses_censored_demonstrations():
    with pytest.raises(ConfigError, match='dapg needs full-state demonstrations'):
        from_dict(ExperimentConfig, {'algorithm': {'name': 'dapg'},
                                     'guidance': {'type': 'demonstrations', 'path': 'd.npz',
                                                  'projection': [0, 1]}})
