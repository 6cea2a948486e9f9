"""DAPG on the shared machinery: augmented natural gradient, weight schedule, no line search."""
import math

from logo_agent.algo.logo import Batch, Learner
from logo_agent.algo.trpo import fisher_vector_product, flat_grad, flat_params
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


def test_dapg_weight_decays_geometrically_as_mjrl_applies_it():
    torch.manual_seed(0)
    learner = dapg_learner(lambda_0=0.3, lambda_1=0.5)
    batch = random_batch(learner)
    for k in range(3):
        stats = learner.update(batch)
        assert stats['dapg_weight'] == pytest.approx(0.3 * 0.5 ** k)  # no max A factor
        assert learner.iterations_done == k + 1


def _mjrl_dapg_step(policy, obs, actions, adv, demo_obs, demo_actions, lam, step_size,
                    damping):
    """Return the parameters after mjrl DAPG.train_from_paths (from its code; F solved exactly)."""
    params = list(policy.parameters())
    adv = (adv - adv.mean()) / (adv.std(unbiased=False) + 1e-6)
    all_adv = 1e-2 * torch.cat([adv / (adv.std(unbiased=False) + 1e-8),
                                lam * torch.ones(demo_obs.shape[0], dtype=adv.dtype)])
    logp = torch.cat([policy.log_prob(obs, actions), policy.log_prob(demo_obs, demo_actions)])
    sample_coef = all_adv.shape[0] / adv.shape[0]
    g = sample_coef * flat_grad((logp * all_adv).mean(), params)
    fvp = fisher_vector_product(policy, obs, damping)
    eye = torch.eye(g.numel(), dtype=g.dtype)
    fisher = torch.stack([fvp(eye[i]) for i in range(g.numel())], 1)
    npg = torch.linalg.solve(fisher, g)
    alpha = math.sqrt(step_size / float(g @ npg))
    return flat_params(policy) + alpha * npg


def test_dapg_step_is_mjrls_step_with_delta_half_its_step_size():
    # A small Gaussian policy, CG run to convergence: the whole update equals mjrl's.
    torch.manual_seed(3)
    rng = np.random.default_rng(3)
    demos = (rng.normal(size=(64, 3)), rng.normal(size=(64, 2)))
    lam_0, lam_1, step_size = 0.2, 0.9, 0.05
    learner = Learner(3, 2, False, AlgoConfig(name='dapg', hidden=(4, 4), dtype='float64',
                                              max_kl=step_size / 2, damping=1e-4,
                                              cg_iters=200, normalize_obs=False,
                                              dapg_lambda_0=lam_0, dapg_lambda_1=lam_1),
                      GuidanceConfig(type='demonstrations', path='unused.npz'),
                      RunningMeanStd(3), demonstrations=demos)
    t, n = 64, 4
    obs = torch.as_tensor(rng.normal(size=(t, n, 3)))
    with torch.no_grad():
        actions = learner.policy.sample(obs)
        logp = learner.policy.log_prob(obs, actions)
    batch = Batch(obs, torch.roll(obs, -1, 0), obs.numpy(), actions, logp,
                  torch.as_tensor(rng.normal(size=(t, n))),
                  torch.zeros(t, n, dtype=torch.bool), torch.zeros(t, n, dtype=torch.bool))
    for k in range(2):
        adv, _ = learner._advantages(batch, batch.rewards, learner.value_reward)
        demo_x, demo_a = learner._demo_tensors()
        expected = _mjrl_dapg_step(learner.policy, batch.flat(obs), batch.flat(actions), adv,
                                   demo_x, demo_a, lam_0 * lam_1 ** k, step_size, 1e-4)
        before = flat_params(learner.policy).clone()
        learner.update(batch)
        moved, want = flat_params(learner.policy) - before, expected - before
        # Equal up to torch's unbiased std in our advantage normalisation (N = 256), which
        # this nearly singular Fisher matrix of a tiny net amplifies to about 1%.
        assert float((moved - want).norm() / want.norm()) < 0.03
        with torch.no_grad():  # the same batch again at k + 1: its log-probs are pi's now
            batch = batch._replace(log_probs=learner.policy.log_prob(obs, actions))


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
