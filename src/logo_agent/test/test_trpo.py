"""TRPO machinery against closed forms: CG, Fisher-vector products, step, line search, GAE."""
from logo_agent.algo.trpo import (conjugate_gradient, fisher_vector_product, fit_value,
                                  flat_params, gae, line_search, set_flat_params,
                                  trust_region_step)
from logo_agent.core.policies import (detach_distribution, kl_divergence, mlp, mlp_jvp,
                                      mlp_trace, mlp_vjp, Policy, tanh, ValueNet)
import pytest
import torch


def test_conjugate_gradient_solves_spd_system():
    g = torch.Generator().manual_seed(0)
    m = torch.randn(20, 20, generator=g, dtype=torch.float64)
    a = m @ m.T + 0.5 * torch.eye(20, dtype=torch.float64)
    b = torch.randn(20, generator=g, dtype=torch.float64)
    x = conjugate_gradient(lambda v: a @ v, b, iters=60, residual_tol=1e-20)
    torch.testing.assert_close(x, torch.linalg.solve(a, b), rtol=1e-6, atol=1e-8)


def exact_kl_hessian(policy, obs):
    """Full Hessian of the mean KL(pi_old || pi_theta) at theta_old by autograd."""
    names = [n for n, _ in policy.named_parameters()]
    shapes = [p.shape for _, p in policy.named_parameters()]
    theta0 = flat_params(policy).clone()
    with torch.no_grad():
        old = detach_distribution(policy.distribution(obs))

    def mean_kl(theta):
        params, offset = {}, 0
        for name, shape in zip(names, shapes):
            n = shape.numel()
            params[name] = theta[offset:offset + n].view(shape)
            offset += n
        out = torch.func.functional_call(policy.net, {k[4:]: v for k, v in params.items()
                                                      if k.startswith('net.')}, (obs,))
        if policy.discrete:
            dist = torch.distributions.Categorical(logits=out)
        else:
            dist = torch.distributions.Normal(out, params['log_std'].exp().expand_as(out))
        return kl_divergence(old, dist).mean()

    return torch.autograd.functional.hessian(mean_kl, theta0)


@pytest.mark.parametrize('discrete', [True, False])
@pytest.mark.parametrize('method', ['analytic', 'hessian'])
def test_fisher_vector_product_equals_exact_kl_hessian(discrete, method):
    torch.manual_seed(1)
    policy = Policy(3, 4 if discrete else 2, discrete, hidden=(5, 5)).double()
    with torch.no_grad():  # move away from the near-uniform initialisation
        for p in policy.parameters():
            p.add_(0.5 * torch.randn_like(p))
    obs = torch.randn(16, 3, dtype=torch.float64)
    hess = exact_kl_hessian(policy, obs)
    fvp = fisher_vector_product(policy, obs, damping=0.0, method=method)
    for _ in range(3):
        v = torch.randn(hess.shape[0], dtype=torch.float64)
        torch.testing.assert_close(fvp(v), hess @ v, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize('discrete', [True, False])
def test_trust_region_step_respects_kl_and_improves_surrogate(discrete):
    torch.manual_seed(2)
    policy = Policy(4, 3, discrete, hidden=(16, 16)).double()
    obs = torch.randn(256, 4, dtype=torch.float64)
    with torch.no_grad():
        actions = policy.sample(obs)
        old = detach_distribution(policy.distribution(obs))
        logp_old = policy.log_prob(obs, actions)
    advantages = torch.randn(256, dtype=torch.float64)
    surr_before = (advantages * 1.0).mean().item()
    max_kl = 0.01
    info = trust_region_step(policy, obs, actions, advantages, max_kl, damping=0.01)
    assert info.accepted
    with torch.no_grad():
        kl = kl_divergence(old, policy.distribution(obs)).mean().item()
        surr_after = (torch.exp(policy.log_prob(obs, actions) - logp_old) * advantages).mean()
    assert kl <= max_kl * 1.0001
    assert kl > 0.1 * max_kl  # it used the trust region, not a vanishing step
    assert surr_after.item() > surr_before
    assert abs(info.kl - kl) < 1e-9


def test_line_search_restores_parameters_on_impossible_step():
    torch.manual_seed(3)
    policy = Policy(4, 3, True, hidden=(8,)).double()
    obs = torch.randn(64, 4, dtype=torch.float64)
    with torch.no_grad():
        actions = policy.sample(obs)
        logp_old = policy.log_prob(obs, actions)
        old = detach_distribution(policy.distribution(obs))
    advantages = torch.randn(64, dtype=torch.float64)
    surr = (torch.exp(policy.log_prob(obs, actions) - logp_old) * advantages).mean()
    grad = torch.autograd.grad(surr, list(policy.parameters()))
    descent = -torch.cat([g.reshape(-1) for g in grad])  # makes the surrogate worse

    def evaluate():
        with torch.no_grad():
            s = (torch.exp(policy.log_prob(obs, actions) - logp_old) * advantages).mean()
            k = kl_divergence(old, policy.distribution(obs)).mean()
        return s.item(), k.item()

    before = flat_params(policy).clone()
    info = line_search(policy, 1e-3 * descent, evaluate, 0.01, surr.item())
    assert not info.accepted
    assert torch.equal(flat_params(policy), before)
    # A huge step in the ascent direction violates the KL bound at every fraction.
    set_flat_params(policy, before)
    info = line_search(policy, -1e4 * descent, evaluate, 1e-6, surr.item(), backtrack_iters=5)
    assert not info.accepted
    assert torch.equal(flat_params(policy), before)


def test_gae_matches_hand_computation_with_truncation_bootstrap():
    gamma, lam = 0.9, 0.8
    # One env, 4 steps: step 1 terminates, step 3 is truncated by the time limit.
    r = torch.tensor([[1.0], [2.0], [0.5], [1.0]])
    v = torch.tensor([[0.5], [1.0], [0.2], [0.4]])
    nv = torch.tensor([[1.0], [7.0], [0.4], [3.0]])  # V(s_{t+1}); 7.0 must be ignored (terminal)
    term = torch.tensor([[False], [True], [False], [False]])
    trunc = torch.tensor([[False], [False], [False], [True]])
    adv, ret = gae(r, v, nv, term, trunc, gamma, lam)
    d3 = 1.0 + gamma * 3.0 - 0.4           # bootstrap on truncation
    d2 = 0.5 + gamma * 0.4 - 0.2
    a3 = d3
    a2 = d2 + gamma * lam * a3
    d1 = 2.0 - 1.0                          # terminal: no bootstrap, no carry
    a1 = d1
    d0 = 1.0 + gamma * 1.0 - 0.5
    a0 = d0 + gamma * lam * a1
    expected = torch.tensor([[a0], [a1], [a2], [a3]])
    torch.testing.assert_close(adv, expected)
    torch.testing.assert_close(ret, expected + v)


@pytest.mark.parametrize('activation', ['tanh', 'relu'])
def test_hand_derivatives_of_the_mlp_equal_autograd(activation):
    torch.manual_seed(4)
    net = mlp(3, 2, (6, 5), activation).double()
    x = torch.randn(10, 3, dtype=torch.float64)
    params = tuple(p.detach() for p in net.parameters())
    names = [n for n, _ in net.named_parameters()]

    def f(*ps):
        return torch.func.functional_call(net, dict(zip(names, ps)), (x,))

    trace = mlp_trace(net, x)
    torch.testing.assert_close(trace.output, net(x))
    tangents = tuple(torch.randn_like(p) for p in params)
    _, expected_jv = torch.func.jvp(f, params, tangents)
    jv = mlp_jvp(net, trace, list(zip(tangents[0::2], tangents[1::2])))
    torch.testing.assert_close(jv, expected_jv, rtol=1e-10, atol=1e-12)
    u = torch.randn(10, 2, dtype=torch.float64)
    expected = torch.autograd.grad((net(x) * u).sum(), list(net.parameters()))
    got = [g for pair in mlp_vjp(net, trace, u) for g in pair]
    for g, e in zip(got, expected):
        torch.testing.assert_close(g, e)


@pytest.mark.parametrize('dtype, bound', [(torch.float32, 2e-7), (torch.float64, 4e-16)])
def test_the_networks_tanh_is_tanh_to_a_few_ulps_and_the_trace_repeats_it(dtype, bound):
    x = torch.cat([torch.linspace(-20.0, 20.0, 400001, dtype=dtype),
                   torch.randn(100000, generator=torch.Generator().manual_seed(0),
                               dtype=dtype)])
    y = tanh(x)
    assert (y.double() - torch.tanh(x.double())).abs().max().item() <= bound
    assert y.abs().max().item() <= 1.0
    assert torch.equal(tanh(torch.zeros(3, dtype=dtype)), torch.zeros(3, dtype=dtype))
    xg = x[-1000:].clone().requires_grad_(True)  # the random values: mostly unsaturated
    (grad,) = torch.autograd.grad(tanh(xg).sum(), xg)
    torch.testing.assert_close(grad, 1.0 - torch.tanh(xg.detach()) ** 2,
                               atol=10 * bound, rtol=0.0)
    # The module forward pass and mlp_trace (in place) compute the same numbers, bit for bit.
    torch.manual_seed(3)
    net = mlp(9, 3, (128, 128), 'tanh').to(dtype)
    obs = torch.randn(2000, 9, dtype=dtype)
    with torch.no_grad():
        assert torch.equal(mlp_trace(net, obs).output, net(obs))


def test_fit_value_reaches_the_ridge_regression_solution_of_a_linear_value():
    """With no hidden layer V is linear: the regularised fit has a closed form."""
    gen = torch.Generator().manual_seed(5)
    x = torch.randn(200, 3, generator=gen, dtype=torch.float64)
    y = x @ torch.tensor([1.0, -2.0, 0.5], dtype=torch.float64) + 3.0 \
        + 0.1 * torch.randn(200, generator=gen, dtype=torch.float64)
    l2 = 0.05
    value = ValueNet(3, hidden=()).double()
    mse = fit_value(value, x, y, iters=50, l2_reg=l2)
    # argmin mean((X w + b - y)^2) + l2 (|w|^2 + b^2): (Z^T Z / n + l2 I) theta = Z^T y / n.
    z = torch.cat([x, torch.ones(200, 1, dtype=torch.float64)], 1)
    theta = torch.linalg.solve(z.T @ z / 200 + l2 * torch.eye(4, dtype=torch.float64),
                               z.T @ y / 200)
    fitted = torch.cat([value.net[0].weight.reshape(-1), value.net[0].bias])
    torch.testing.assert_close(fitted, theta, rtol=1e-6, atol=1e-8)
    assert mse == pytest.approx((z @ theta - y).pow(2).mean().item(), rel=1e-6)


def test_a_conjugate_gradient_iterate_has_x_a_x_equal_to_x_b_before_convergence():
    """What the trust-region step's length relies on: s^T (F + damping I) s = s^T g."""
    torch.manual_seed(6)
    policy = Policy(4, 2, False, hidden=(16, 16)).double()
    obs = torch.randn(128, 4, dtype=torch.float64)
    fvp = fisher_vector_product(policy, obs, damping=0.1)
    g = torch.randn(sum(p.numel() for p in policy.parameters()), dtype=torch.float64)
    for iters in (1, 3, 6):
        x = conjugate_gradient(fvp, g, iters=iters)
        assert (fvp(x) - g).norm() > 1e-3 * g.norm()  # not converged
        torch.testing.assert_close(torch.dot(x, g), torch.dot(x, fvp(x)), rtol=1e-9, atol=0.0)


@pytest.mark.parametrize('discrete', [True, False])
@pytest.mark.parametrize('dtype', [torch.float32, torch.float64])
def test_policy_log_prob_in_closed_form_equals_the_distribution_and_its_gradient(discrete, dtype):
    torch.manual_seed(8)
    policy = Policy(4, 3, discrete, hidden=(8,)).to(dtype)
    with torch.no_grad():
        for p in policy.parameters():
            p.add_(0.5 * torch.randn_like(p))
    obs = torch.randn(32, 4, dtype=dtype)
    with torch.no_grad():
        actions = policy.sample(obs)
    dist = policy.distribution(obs)
    expected = dist.log_prob(actions) if discrete else dist.log_prob(actions).sum(-1)
    got = policy.log_prob(obs, actions)
    assert torch.equal(got, expected)  # the same formulas: the same floating-point numbers
    params = list(policy.parameters())
    for g, e in zip(torch.autograd.grad(got.sum(), params),
                    torch.autograd.grad(expected.sum(), params)):
        torch.testing.assert_close(g, e)
