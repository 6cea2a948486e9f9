"""Trust-region step and GAE against dense, hand-computed answers."""
import copy
import math

from logo_agent.algo.trpo import (flat_params, gae, line_search, set_flat_params,
                                  trust_region_step)
from logo_agent.core.policies import detach_distribution, kl_divergence, Policy
import pytest
import torch


def dense_fisher(policy, obs):
    """Return the Hessian of the mean KL(pi_old || pi_theta) at theta_old, by autograd (dense)."""
    names = [n for n, _ in policy.named_parameters()]
    shapes = [p.shape for _, p in policy.named_parameters()]
    with torch.no_grad():
        old = detach_distribution(policy.distribution(obs))

    def mean_kl(theta):
        params, offset = {}, 0
        for name, shape in zip(names, shapes):
            params[name] = theta[offset:offset + shape.numel()].view(shape)
            offset += shape.numel()
        out = torch.func.functional_call(
            policy.net, {k[4:]: v for k, v in params.items() if k.startswith('net.')}, (obs,))
        dist = torch.distributions.Normal(out, params['log_std'].exp().expand_as(out))
        return kl_divergence(old, dist).mean()

    return torch.autograd.functional.hessian(mean_kl, flat_params(policy).clone())


def linear_gaussian_problem(seed=0, n=400):
    """Build a linear-mean Gaussian policy whose mean KL is exactly quadratic along the step.

    Actions sit at mean +- sigma, so the surrogate's gradient in log_std is zero; the Fisher
    is block diagonal (mean weights | log_std), so the step leaves log_std alone and the KL
    of a step d in the weights is exactly d^T F d / 2.
    """
    gen = torch.Generator().manual_seed(seed)
    policy = Policy(3, 2, False, hidden=()).double()
    with torch.no_grad():
        for p in policy.net.parameters():
            p.copy_(torch.randn(p.shape, generator=gen, dtype=torch.float64))
        policy.log_std.fill_(-0.5)
    obs = torch.randn(n, 3, generator=gen, dtype=torch.float64)
    signs = torch.randint(0, 2, (n, 2), generator=gen).double() * 2 - 1
    with torch.no_grad():
        actions = policy.net(obs) + signs * policy.log_std.exp()
    advantages = torch.randn(n, generator=gen, dtype=torch.float64)
    return policy, obs, actions, advantages


def test_trust_region_step_has_kl_delta_and_the_natural_gradient_direction():
    policy, obs, actions, adv = linear_gaussian_problem()
    theta0 = flat_params(policy).clone()
    fisher = dense_fisher(policy, obs)
    logp = policy.log_prob(obs, actions)
    g = torch.autograd.grad((torch.exp(logp - logp.detach()) * adv).mean(),
                            list(policy.parameters()))
    g = torch.cat([x.reshape(-1) for x in g])
    n_log_std = 2  # policy.parameters(): log_std first, then net.*
    assert torch.all(g[:n_log_std].abs() < 1e-12)
    # The dense solve on the mean-weight block (F is block diagonal: log_std block = 2 I).
    block = fisher[n_log_std:, n_log_std:]
    direction = torch.linalg.solve(block, g[n_log_std:])
    delta, coeff = 0.01, 0.8
    with torch.no_grad():
        old = detach_distribution(policy.distribution(obs))
    info = trust_region_step(policy, obs, actions, adv, delta, damping=0.0, cg_iters=50,
                             backtrack_coeff=coeff)
    assert info.accepted
    step = flat_params(policy) - theta0
    assert torch.all(step[:n_log_std] == 0.0)
    cos = torch.dot(step[n_log_std:], direction) / (step[n_log_std:].norm() * direction.norm())
    assert cos.item() > 1.0 - 1e-6  # CG stops at a squared residual of 1e-10
    # Full step sqrt(2 delta / g^T F^-1 g) F^-1 g has KL = delta exactly; the line search may
    # take frac = coeff ** i of it (KL = frac^2 delta), and needs at most one backtrack here.
    expected = math.sqrt(2.0 * delta / torch.dot(g[n_log_std:], direction).item()) \
        * info.step_fraction * direction
    assert ((step[n_log_std:] - expected).norm() / expected.norm()).item() < 1e-3
    with torch.no_grad():
        kl = kl_divergence(old, policy.distribution(obs)).mean().item()
    assert info.step_fraction in (1.0, coeff)
    assert kl == pytest.approx(delta * info.step_fraction ** 2, rel=1e-6)
    assert info.kl == pytest.approx(kl, rel=1e-12)


def test_full_step_has_kl_delta_even_when_conjugate_gradient_stops_early():
    """The step length uses s^T F s of the CG iterate s, not g^T s (equal only at the solve)."""
    policy, obs, actions, adv = linear_gaussian_problem(seed=2)
    delta = 0.01
    with torch.no_grad():
        old = detach_distribution(policy.distribution(obs))
    info = trust_region_step(policy, obs, actions, adv, delta, damping=0.0, cg_iters=2)
    assert info.accepted
    with torch.no_grad():
        kl = kl_divergence(old, policy.distribution(obs)).mean().item()
    assert kl == pytest.approx(delta * info.step_fraction ** 2, rel=1e-6)


def test_official_line_search_accepts_a_kl_violating_step_ours_rejects():
    policy, obs, actions, adv = linear_gaussian_problem(seed=1)
    theta0 = flat_params(policy).clone()
    with torch.no_grad():
        old = detach_distribution(policy.distribution(obs))
        logp_old = policy.log_prob(obs, actions)
    logp = policy.log_prob(obs, actions)
    surr = (torch.exp(logp - logp_old) * adv).mean()
    g = torch.cat([x.reshape(-1) for x in torch.autograd.grad(surr, list(policy.parameters()))])

    def evaluate():
        with torch.no_grad():
            s = (torch.exp(policy.log_prob(obs, actions) - logp_old) * adv).mean().item()
            k = kl_divergence(old, policy.distribution(obs)).mean().item()
        return s, k

    full = 1e-3 * g / g.norm()  # tiny ascent step: the surrogate improves almost linearly
    expected = torch.dot(g, full).item()
    info = line_search(policy, full, evaluate, 1e-12, surr.item(), rule='official',
                       expected_improvement=expected)
    assert info.accepted and info.step_fraction == 1.0 and info.kl > 1e-12
    set_flat_params(policy, theta0)
    info = line_search(policy, full, evaluate, 1e-12, surr.item(), rule='ours')
    assert not info.accepted and torch.equal(flat_params(policy), theta0)


def test_gae_bootstraps_a_mid_batch_truncation_and_cuts_the_next_episode():
    gamma, lam = 0.9, 0.7
    # Two envs, five steps. Env 0: truncated (time limit) at t=1, a new episode from t=2,
    # cut by the rollout's end at t=4. Env 1: terminated at t=2, a new episode from t=3.
    r = torch.tensor([[1.0, 0.5], [2.0, 1.0], [0.0, 3.0], [1.0, 0.0], [0.5, 2.0]])
    v = torch.tensor([[0.3, 0.2], [0.6, 0.4], [0.1, 0.9], [0.2, 0.5], [0.4, 0.1]])
    nv = torch.tensor([[0.6, 0.4], [5.0, 0.9], [0.2, 8.0], [0.4, 0.1], [0.7, 0.3]])
    term = torch.tensor([[False, False], [False, False], [False, True], [False, False],
                         [False, False]])
    trunc = torch.tensor([[False, False], [True, False], [False, False], [False, False],
                          [True, True]])
    adv, ret = gae(r, v, nv, term, trunc, gamma, lam)
    # Env 0, second episode (t = 2..4, bootstrapped at the cut with V(s_5) = 0.7).
    d4 = 0.5 + gamma * 0.7 - 0.4
    d3 = 1.0 + gamma * 0.4 - 0.2
    d2 = 0.0 + gamma * 0.2 - 0.1
    a4 = d4
    a3 = d3 + gamma * lam * a4
    a2 = d2 + gamma * lam * a3
    # Env 0, first episode: truncated at t=1, so bootstrap with V(s_2') = 5.0 and no carry.
    d1 = 2.0 + gamma * 5.0 - 0.6
    d0 = 1.0 + gamma * 0.6 - 0.3
    a1 = d1
    a0 = d0 + gamma * lam * a1
    # Env 1: terminal at t=2 (V(s_3') = 8.0 ignored), new episode t = 3..4.
    b4 = 2.0 + gamma * 0.3 - 0.1
    b3 = (0.0 + gamma * 0.1 - 0.5) + gamma * lam * b4
    b2 = 3.0 - 0.9
    b1 = (1.0 + gamma * 0.9 - 0.4) + gamma * lam * b2
    b0 = (0.5 + gamma * 0.4 - 0.2) + gamma * lam * b1
    expected = torch.tensor([[a0, b0], [a1, b1], [a2, b2], [a3, b3], [a4, b4]])
    torch.testing.assert_close(adv, expected)
    torch.testing.assert_close(ret, expected + v)


@pytest.mark.parametrize('discrete', [False, True])
@pytest.mark.parametrize('max_kl', [0.01, 0.2])
def test_trust_region_step_in_float32_agrees_with_float64(discrete, max_kl):
    """The float32 step's KL and surrogate gain are those of float64 on one fixed batch.

    5000 samples, the 128x128 network of the MuJoCo configs, weights moved off the
    initialisation.
    Measured over 6 seeds x both kinds x both radii: relative differences <= 1.2e-5 and the
    same line-search fraction; the bound, 1e-3, holds with two orders of magnitude to spare.
    """
    gen = torch.Generator().manual_seed(7)
    torch.manual_seed(7)
    policy = Policy(9, 5 if discrete else 1, discrete).double()
    with torch.no_grad():
        for p in policy.net.parameters():
            p.add_(0.3 * torch.randn(p.shape, generator=gen, dtype=torch.float64))
    obs = 2.0 * torch.randn(5000, 9, generator=gen, dtype=torch.float64)
    with torch.no_grad():
        actions = policy.sample(obs, generator=gen)
    adv = torch.randn(5000, generator=gen, dtype=torch.float64)
    adv = (adv - adv.mean()) / adv.std()
    steps = {}
    for dtype in (torch.float64, torch.float32):
        trial = copy.deepcopy(policy).to(dtype)
        steps[dtype] = trust_region_step(trial, obs.to(dtype),
                                         actions if discrete else actions.to(dtype),
                                         adv.to(dtype), max_kl, damping=0.01)
    double, single = steps[torch.float64], steps[torch.float32]
    assert double.accepted and single.accepted
    assert single.step_fraction == double.step_fraction
    assert single.kl == pytest.approx(double.kl, rel=1e-3)
    assert single.improvement == pytest.approx(double.improvement, rel=1e-3)


def test_a_fisher_from_every_other_sample_sets_the_direction_and_the_whole_batch_the_bound():
    """``fisher_obs``: F (hence F^-1 g) from the subset; the KL bound still holds on all of obs.

    On the linear-Gaussian problem the direction is the dense solve on the subset's Fisher.
    A Fisher from every 8th sample misjudges the whole batch's curvature, so its full step
    breaks the bound there and the line search has to backtrack to a step that keeps it.
    """
    policy, obs, actions, adv = linear_gaussian_problem(seed=3)
    theta0 = flat_params(policy).clone()
    n_log_std = 2
    logp = policy.log_prob(obs, actions)
    g = torch.autograd.grad((torch.exp(logp - logp.detach()) * adv).mean(),
                            list(policy.parameters()))
    g = torch.cat([x.reshape(-1) for x in g])[n_log_std:]
    with torch.no_grad():
        old = detach_distribution(policy.distribution(obs))
    for stride in (2, 8):
        subset = obs[::stride]
        direction = torch.linalg.solve(dense_fisher(policy, subset)[n_log_std:, n_log_std:], g)
        delta = 0.01
        info = trust_region_step(policy, obs, actions, adv, delta, damping=0.0, cg_iters=50,
                                 backtrack_coeff=0.8, fisher_obs=subset)
        assert info.accepted
        step = (flat_params(policy) - theta0)[n_log_std:]
        cos = torch.dot(step, direction) / (step.norm() * direction.norm())
        assert cos.item() > 1.0 - 1e-6
        with torch.no_grad():
            kl = kl_divergence(old, policy.distribution(obs)).mean().item()
        assert kl <= delta and info.kl == pytest.approx(kl, rel=1e-12)
        if stride == 8:  # the subset's full step broke the bound on the whole batch
            assert info.step_fraction < 1.0
        set_flat_params(policy, theta0)


def test_a_float32_policy_solving_its_direction_in_float64_takes_the_float64_step():
    """``direction_dtype``: F^-1 g in float64 for a float32 policy matches the float64 step.

    The batch looks like delayed IDP's early ones: two inputs sit near 1 (the cosines) and one
    is always 0, the network is at its initialisation. Ten CG iterations in float32 follow
    float64's for seven and then part (the residual is not monotone and float32 loses the
    Krylov basis): the full step ends 13% away from float64's. With the products and CG in
    float64 the gap is what g's float32 rounding leaves, about 1e-5. On real IDP batches the
    medians were 32% and 1.8% (benchmarks/results/update_value_iters.md).
    """
    gen = torch.Generator().manual_seed(7)
    torch.manual_seed(7)
    policy = Policy(9, 1, False).double()
    mean = torch.tensor([0., 0., 0., 1., 1., 0., 0., 0., 0.], dtype=torch.float64)
    obs = mean + torch.randn(5000, 9, generator=gen, dtype=torch.float64)
    obs[:, 8] = 0.0
    with torch.no_grad():
        actions = policy.sample(obs, generator=gen)
    adv = torch.randn(5000, generator=gen, dtype=torch.float64)
    adv = (adv - adv.mean()) / adv.std()

    def full_step(dtype, direction_dtype=None):
        trial = copy.deepcopy(policy).to(dtype)
        theta0 = flat_params(trial).clone()
        info = trust_region_step(trial, obs.to(dtype), actions.to(dtype), adv.to(dtype), 0.01,
                                 damping=0.01, rule='none', direction_dtype=direction_dtype)
        assert info.accepted
        assert all(p.dtype == dtype for p in trial.parameters())
        return (flat_params(trial) - theta0).double()

    reference = full_step(torch.float64)
    single = full_step(torch.float32)
    mixed = full_step(torch.float32, torch.float64)

    def gap(step):
        return ((step - reference).norm() / reference.norm()).item()

    assert gap(mixed) < 1e-3
    assert gap(single) > 1e-2  # the failure the option exists for
