"""Trust-region machinery shared by TRPO, LOGO and the baselines.

Every LOGO iteration is two steps of this kind (paper, eq. "logo-update-equations"):
``theta + sqrt(2 delta / (g^T F^-1 g)) F^-1 g``, with ``F^-1 g`` found by conjugate gradient
on Fisher-vector products and a backtracking line search on the step. Pure torch helpers:

* ``gae``: generalised advantage estimation that keeps ``terminated`` (no bootstrap) and
  ``truncated`` / end-of-rollout (bootstrap with V(s_{t+1})) apart.
* ``conjugate_gradient``: solves ``A x = b`` for SPD ``A`` given only ``v -> A v``.
* ``fisher_vector_product``: ``F v`` with F the Hessian of the mean KL at the current
  parameters, analytic (Jacobian^T M Jacobian, M the Fisher of the output distribution) or by
  double back-propagation of the KL.
* ``trust_region_step``: the natural-gradient step with a backtracking line search whose
  acceptance rule is ``ours`` (the mean KL is within the bound AND the surrogate improves) or
  ``official`` (the rule of the authors' code, from the PyTorch TRPO code base LOGO was built
  on: the actual improvement of the surrogate is more than 0.1 of the linear prediction, no
  KL check, so a step of any size along the natural gradient may be taken) or ``none`` (the
  full step, always: the normalised natural policy gradient of NPG / DAPG). A rejected step
  restores the old parameters exactly.
* ``fit_value``: L-BFGS regression of V(s) on returns with L2 regularisation;
  ``ValueFits`` runs the fits of one iteration on their own threads.
"""
import copy
import math
import threading
from typing import Any, Callable, Dict, List, NamedTuple, Optional, Tuple

from logo_agent.core.policies import (detach_distribution, kl_divergence, mlp_jvp, mlp_linears,
                                      mlp_trace, mlp_vjp, Policy, ValueNet)
import numpy as np
import torch
from torch import nn


def flat_params(module: nn.Module) -> torch.Tensor:
    return torch.cat([p.data.reshape(-1) for p in module.parameters()])


def set_flat_params(module: nn.Module, flat: torch.Tensor) -> None:
    offset = 0
    for p in module.parameters():
        n = p.numel()
        p.data.copy_(flat[offset:offset + n].view_as(p))
        offset += n


def flat_grad(output: torch.Tensor, params, create_graph: bool = False,
              retain_graph: Optional[bool] = None) -> torch.Tensor:
    grads = torch.autograd.grad(output, list(params), create_graph=create_graph,
                                retain_graph=retain_graph, allow_unused=True)
    return torch.cat([(torch.zeros_like(p) if g is None else g).reshape(-1)
                      for g, p in zip(grads, params)])


def gae(rewards: torch.Tensor, values: torch.Tensor, next_values: torch.Tensor,
        terminated: torch.Tensor, truncated: torch.Tensor, gamma: float, lam: float):
    """Generalised advantage estimation over time-major arrays of shape (T, N).

    ``next_values[t]`` is V(s_{t+1}) of the true successor (the final observation of an episode
    that ended at t). ``terminated[t]``: s_{t+1} is terminal, so no bootstrap:
    ``delta_t = r_t + gamma (1 - terminated_t) V(s_{t+1}) - V(s_t)``. ``truncated[t]``
    (time limit) or the last row of the rollout: bootstrap with V(s_{t+1}) but do not carry the
    advantage of the next (new) episode: ``A_t = delta_t + gamma lam (1 - done_t) A_{t+1}`` with
    ``done = terminated | truncated``. Returns (advantages, returns = advantages + values).
    """
    not_term = 1.0 - terminated.to(values.dtype)
    not_done = 1.0 - (terminated | truncated).to(values.dtype)
    deltas = rewards + gamma * not_term * next_values - values
    # The backward recursion on numpy views of the same arrays (a torch op per step of a
    # 1000-step rollout costs more than the arithmetic).
    carry = (gamma * lam * not_done).numpy()
    d = deltas.numpy()
    adv = torch.zeros_like(values)
    out = adv.numpy()
    last = np.zeros_like(out[0])
    for t in range(values.shape[0] - 1, -1, -1):
        last = d[t] + carry[t] * last
        out[t] = last
    return adv, adv + values


def conjugate_gradient(avp: Callable[[torch.Tensor], torch.Tensor], b: torch.Tensor,
                       iters: int = 10, residual_tol: float = 1e-10) -> torch.Tensor:
    """Solve ``A x = b`` for symmetric positive definite A (Hestenes-Stiefel CG).

    At most ``iters`` products ``A p``; stops early once ``r^T r < residual_tol``. Every
    iterate x_k (from x_0 = 0) lies in the Krylov space its residual is orthogonal to, so
    ``x_k^T A x_k = x_k^T b`` whether or not CG has converged.
    """
    x = torch.zeros_like(b)
    r = b.clone()
    p = b.clone()
    rr = torch.dot(r, r)
    for _ in range(iters):
        if rr < residual_tol:
            break
        ap = avp(p)
        alpha = rr / torch.dot(p, ap)
        x.add_(p, alpha=alpha)
        r.sub_(ap, alpha=alpha)
        rr_new = torch.dot(r, r)
        p = torch.add(r, p, alpha=rr_new / rr)
        rr = rr_new
    return x


def _flat_slices(module: nn.Module) -> Dict[int, slice]:
    """Map id(parameter) -> its slice of :func:`flat_params` (``parameters()`` order)."""
    slices, offset = {}, 0
    for p in module.parameters():
        slices[id(p)] = slice(offset, offset + p.numel())
        offset += p.numel()
    return slices


def fisher_vector_product(policy: Policy, obs: torch.Tensor, damping: float = 0.0,
                          method: str = 'analytic') -> Callable[[torch.Tensor], torch.Tensor]:
    """Return ``v -> (F + damping I) v``, F the Hessian of mean_s KL(pi_old(s) || pi_theta(s)).

    At theta = theta_old the Hessian of the mean KL equals the Fisher information matrix
    ``E_s[J^T M J]``, J the Jacobian of the network output (logits or mean) w.r.t. theta and
    M the Fisher of the output distribution: ``diag(p) - p p^T`` for a categorical,
    ``diag(1 / sigma^2)`` for the Gaussian mean, and 2 per log-std entry.
    ``method='analytic'`` computes ``J^T (M (J v)) / N`` by hand on one kept forward pass
    (``mlp_jvp`` then ``mlp_vjp``: four (N x 128) x (128 x 128) products per call for the
    128x128 net); ``method='hessian'`` differentiates the KL twice instead (same value).
    Measured, set-up plus 10 products on 5000 samples of the 128x128 net, one thread, shared
    machine: analytic 15 ms vs hessian 34 ms in float32, 32 vs 63 ms in float64
    (``torch.func.jvp``: 23 and 55 ms).
    """
    params = list(policy.parameters())
    if method == 'hessian':
        with torch.no_grad():
            old = detach_distribution(policy.distribution(obs))
        kl = kl_divergence(old, policy.distribution(obs)).mean()
        grad_kl = flat_grad(kl, params, create_graph=True)

        def hvp(v: torch.Tensor) -> torch.Tensor:
            return flat_grad(torch.dot(grad_kl, v), params, retain_graph=True) + damping * v
        return hvp
    if method != 'analytic':
        raise ValueError(f"fvp method must be 'analytic' or 'hessian', got {method!r}")
    # Flat layout follows policy.parameters(): the module's own parameter (log_std) comes
    # before the sub-module's (net.*), so locate every slice by identity.
    slices = _flat_slices(policy)
    layers = [(slices[id(lin.weight)], slices[id(lin.bias)], lin.weight.shape)
              for lin in mlp_linears(policy.net)]
    trace = mlp_trace(policy.net, obs)
    n = obs.shape[0]
    if policy.discrete:
        probs = torch.softmax(trace.output, -1)
    else:
        scale = torch.exp(-2.0 * policy.log_std.detach()) / n
        log_std = slices[id(policy.log_std)]

    def fvp(v: torch.Tensor) -> torch.Tensor:
        jv = mlp_jvp(policy.net, trace, [(v[w].view(shape), v[b]) for w, b, shape in layers])
        if policy.discrete:
            pjv = probs * jv
            mjv = (pjv - probs * pjv.sum(-1, keepdim=True)) / n
        else:
            mjv = jv * scale
        result = torch.empty_like(v)
        for (w, b, _), (gw, gb) in zip(layers, mlp_vjp(policy.net, trace, mjv)):
            result[w] = gw.reshape(-1)
            result[b] = gb
        if not policy.discrete:
            result[log_std] = 2.0 * v[log_std]
        if damping:
            result.add_(v, alpha=damping)
        return result
    return fvp


LINE_SEARCH_RULES = ('ours', 'official', 'none')
#: ``official`` accepts a fraction when actual / predicted improvement exceeds this.
OFFICIAL_ACCEPT_RATIO = 0.1


class StepInfo(NamedTuple):
    accepted: bool
    kl: float               # mean KL(pi_old || pi_new) of the accepted step (0 if rejected)
    improvement: float      # surrogate(new) - surrogate(old) (0 if rejected)
    step_fraction: float    # fraction of the full step taken (0 if rejected)


REJECTED = StepInfo(False, 0.0, 0.0, 0.0)


def line_search(policy: Policy, full_step: torch.Tensor,
                evaluate: Callable[[], tuple], max_kl: float, surrogate_old: float,
                backtrack_iters: int = 10, backtrack_coeff: float = 0.8, rule: str = 'ours',
                expected_improvement: float = math.nan) -> StepInfo:
    """Backtrack along ``full_step`` from the current parameters.

    ``evaluate() -> (surrogate, mean_kl)`` at the policy's current parameters. The fraction
    ``backtrack_coeff ** i`` (i = 0, 1, ...) is accepted when

    * ``rule='ours'``: ``mean_kl <= max_kl`` and ``surrogate > surrogate_old``;
    * ``rule='official'``: ``(surrogate - surrogate_old) / (frac * expected_improvement) >
      0.1``, ``expected_improvement = g^T full_step`` the linear prediction (the KL is
      reported, not checked);
    * ``rule='none'``: always, at the full step (no search).

    If none is, the old parameters are restored exactly and ``accepted=False`` is returned.
    """
    if rule not in LINE_SEARCH_RULES:
        raise ValueError(f'line search rule must be one of {LINE_SEARCH_RULES}, got {rule!r}')
    old = flat_params(policy).clone()
    for i in range(1 if rule == 'none' else backtrack_iters):
        frac = backtrack_coeff ** i
        set_flat_params(policy, old + frac * full_step)
        surrogate, kl = evaluate()
        if rule == 'none':
            ok = math.isfinite(surrogate) and math.isfinite(kl)
        elif rule == 'official':
            ratio = (surrogate - surrogate_old) / (frac * expected_improvement)
            ok = math.isfinite(ratio) and ratio > OFFICIAL_ACCEPT_RATIO
        else:
            ok = math.isfinite(surrogate) and kl <= max_kl and surrogate > surrogate_old
        if ok:
            return StepInfo(True, kl, surrogate - surrogate_old, frac)
    set_flat_params(policy, old)
    return REJECTED


def trust_region_step(policy: Policy, obs: torch.Tensor, actions: torch.Tensor,
                      advantages: torch.Tensor, max_kl: float,
                      sample_log_probs: Optional[torch.Tensor] = None,
                      damping: float = 0.1, cg_iters: int = 10, backtrack_iters: int = 10,
                      backtrack_coeff: float = 0.8, fvp_method: str = 'analytic',
                      rule: str = 'ours', demonstrations: Optional[tuple] = None,
                      fisher_obs: Optional[torch.Tensor] = None,
                      direction_dtype: Optional[torch.dtype] = None) -> StepInfo:
    """Maximise ``mean(pi_theta(a|s) / pi_sample(a|s) * A)`` s.t. mean KL(pi_cur || pi) <= max_kl.

    ``sample_log_probs`` are log-probabilities of the policy that collected the samples (for the
    guidance step on a reused batch that is pi_k while the trust region is around pi_{k+1/2});
    by default the current policy. The step is ``sqrt(2 max_kl / (s^T F s)) s`` with
    ``s = F^-1 g`` from ``conjugate_gradient`` (paper, eq. "logo-update-equations"), F the
    Fisher matrix on ``fisher_obs`` (default ``obs``); ``rule`` is the line search's
    acceptance rule (``line_search``).

    ``fisher_obs`` a subset of ``obs`` (e.g. every k-th time step of the rollout, as OpenAI
    Baselines' TRPO estimates F on every 5th sample) makes conjugate gradient cost about its
    share of the batch. g, the surrogate and the line search's KL stay on the whole batch, so
    the accepted step keeps the trust region on it: a subsampled F only sets the direction
    and the first step length.

    ``demonstrations = (demo_obs, demo_actions, weight)`` augments the objective as DAPG does
    (Rajeswaran et al. 2018, eq. 6): the demonstration pairs enter the mean with advantage
    ``weight``, so g gains ``weight * sum grad log pi(a_d|s_d) / (N + M)``; F stays on the
    policy's samples.

    ``direction_dtype`` (e.g. float64 for a float32 policy) solves for ``s = F^-1 g`` in that
    precision: the Fisher products run on a copy of the policy in it, and conjugate gradient
    iterates in it; g, the surrogate and the line search stay in the policy's dtype. Measured
    on delayed IDP, a float32 run learns like a float64 one only when this direction is
    solved in float64 (benchmarks/results/update_value_iters.md).
    """
    params = list(policy.parameters())
    with torch.no_grad():
        old_dist = detach_distribution(policy.distribution(obs))
        if sample_log_probs is None:
            sample_log_probs = policy.log_prob(obs, actions)

    if demonstrations is not None:
        demo_obs, demo_actions, weight = demonstrations
        with torch.no_grad():
            demo_log_probs = policy.log_prob(demo_obs, demo_actions)
        total = obs.shape[0] + demo_obs.shape[0]

    def surrogate_fn() -> torch.Tensor:
        ratio = torch.exp(policy.log_prob(obs, actions) - sample_log_probs)
        if demonstrations is None:
            return (ratio * advantages).mean()
        demo_ratio = torch.exp(policy.log_prob(demo_obs, demo_actions) - demo_log_probs)
        return ((ratio * advantages).sum() + weight * demo_ratio.sum()) / total

    def evaluate() -> tuple:
        with torch.no_grad():
            surr = surrogate_fn().item()
            kl = kl_divergence(old_dist, policy.distribution(obs)).mean().item()
        return surr, kl

    surrogate = surrogate_fn()
    g = flat_grad(surrogate, params)
    surrogate_old = surrogate.item()
    if not torch.isfinite(g).all() or float(g.abs().max()) == 0.0:
        return REJECTED
    f_obs = obs if fisher_obs is None else fisher_obs
    f_policy, f_g = policy, g
    if direction_dtype is not None and direction_dtype != g.dtype:
        f_policy = copy.deepcopy(policy).to(direction_dtype)
        f_obs, f_g = f_obs.to(direction_dtype), g.to(direction_dtype)
    fvp = fisher_vector_product(f_policy, f_obs, damping, fvp_method)
    step_dir = conjugate_gradient(fvp, f_g, cg_iters)
    shs = torch.dot(step_dir, f_g).item()  # = s^T (F + damping I) s (conjugate_gradient)
    if not math.isfinite(shs) or shs <= 0.0:
        return REJECTED
    full_step = (math.sqrt(2.0 * max_kl / shs) * step_dir).to(g.dtype)
    return line_search(policy, full_step, evaluate, max_kl, surrogate_old,
                       backtrack_iters, backtrack_coeff, rule,
                       expected_improvement=torch.dot(g, full_step).item())


def fit_value(value_net: ValueNet, obs: torch.Tensor, returns: torch.Tensor,
              iters: int = 25, l2_reg: float = 1e-3) -> float:
    """Regress V(s) on the returns by L-BFGS (as the authors' code does); returns the final MSE.

    Minimises ``mean((V(s) - R)^2) + l2_reg * |w|^2`` (w every parameter) with at most
    ``iters`` L-BFGS iterations (strong-Wolfe line search, history 10). The loss and its
    gradient come from one kept forward pass and a hand back-propagation (``mlp_vjp``).
    """
    net = value_net.net
    params = list(net.parameters())
    opt = torch.optim.LBFGS(params, max_iter=iters, history_size=10,
                            line_search_fn='strong_wolfe')
    n = obs.shape[0]

    def closure() -> torch.Tensor:
        trace = mlp_trace(net, obs)
        err = trace.output.squeeze(-1) - returns
        loss = err.pow(2).mean()
        grads = mlp_vjp(net, trace, (2.0 / n) * err.unsqueeze(-1))
        for p, g in zip(params, (g for pair in grads for g in pair)):
            loss = loss + l2_reg * p.detach().pow(2).sum()
            p.grad = g.add(p.detach(), alpha=2.0 * l2_reg)
        return loss

    opt.step(closure)
    with torch.no_grad():
        return (value_net(obs) - returns).pow(2).mean().item()


class ValueFits:
    """The value fits of one update, each started as soon as its returns are known.

    ``with ValueFits(overlap, iters, l2) as fits: fits.start('value_loss', net, obs, ret)``
    runs :func:`fit_value` on its own thread when ``overlap`` (else at once, in the caller's
    thread) and :attr:`losses` holds each fit's final MSE after the block. The block's own
    work (the trust-region steps) must not read the value nets being fitted; it may read
    ``obs`` and the returns, which the fits only read. Each fit is the same sequence of
    torch operations on either thread, so the nets end bit-identical; torch releases the
    GIL inside its kernels, so on two cores a fit and a trust-region step run side by side.
    Leaving the block waits for every fit, also on an error; a fit's own error is raised
    then (the block's error, if any, wins).
    """

    def __init__(self, overlap: bool, iters: int = 25, l2_reg: float = 1e-3) -> None:
        self.overlap, self.iters, self.l2_reg = overlap, iters, l2_reg
        self.losses: Dict[str, float] = {}
        self._threads: List[Tuple[str, threading.Thread, Dict[str, Any]]] = []

    def start(self, key: str, value_net: ValueNet, obs: torch.Tensor,
              returns: torch.Tensor) -> None:
        if not self.overlap:
            self.losses[key] = fit_value(value_net, obs, returns, self.iters, self.l2_reg)
            return
        out: Dict[str, Any] = {}

        def run() -> None:
            try:
                out['loss'] = fit_value(value_net, obs, returns, self.iters, self.l2_reg)
            except BaseException as exc:  # noqa: B902 - re-raised in the caller's thread
                out['error'] = exc

        thread = threading.Thread(target=run, name=f'fit {key}', daemon=True)
        thread.start()
        self._threads.append((key, thread, out))

    def __enter__(self) -> 'ValueFits':
        return self

    def __exit__(self, kind: Any, error: Any, trace: Any) -> None:
        failure = None
        for key, thread, out in self._threads:
            thread.join()
            if 'error' in out and failure is None:
                failure = out['error']
            elif 'loss' in out:
                self.losses[key] = out['loss']
        self._threads = []
        if failure is not None and kind is None:
            raise failure
