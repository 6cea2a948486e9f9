"""LOGO and its baselines, each one function per iteration on the same TRPO machinery.

:func:`logo_iteration` is Algorithm 1 of the paper (appendix "Details of the Practical
Algorithm") for one iteration k, top to bottom; the docstring maps it line by line. The
baselines are their own short functions on the same pieces (:data:`ALGORITHMS`):

* ``trpo``: the improvement step only (on a dense env this is the expert);
* ``bc``: behavior cloning at setup, no update afterwards;
* ``bc_trpo``: behavior cloning at setup, then TRPO;
* ``gail`` (Ho & Ermon 2016): TRPO on the discriminator reward -C (by default -log(1 - B));
* ``pofd`` (Kang et al. 2018): TRPO on r + lambda * (-C);
* ``dapg`` (Rajeswaran et al. 2018, as mjrl runs it): behavior cloning at setup (std from the
  demonstrations' action spread), then the normalised natural policy gradient on the task
  advantage augmented with the demonstrations weighted ``lambda_0 * lambda_1 ** k``.

Each algorithm is ``setup(learner) -> stats`` (once, before iteration 0, not on resume) and
``iteration(learner, collect, delta_k=None) -> IterationResult``; ``collect()`` returns a
fresh batch from the current policy (the trainer's rollout), so an algorithm that needs a
second batch (LOGO with ``guidance.batch: fresh``) asks for it where Algorithm 1 does.

Guidance batch. Algorithm 1 line 13 estimates h_k with samples of pi_{k+1/2}; the authors'
released code reuses D_{pi_k} (the same states, actions and pi_k log-probabilities as importance
weights). The default here is ``reuse``: it costs no extra environment steps, so LOGO runs on the
same sample budget as every baseline (the paper compares all methods at the same batch size),
and pi_{k+1/2} is within delta = 0.01 of pi_k, so the importance ratio pi / pi_k keeps the
surrogate estimate nearly on-policy. ``fresh`` (Algorithm 1 as written) collects a second batch
with pi_{k+1/2}, doubling the environment steps per iteration; C is then evaluated on it.

Separate value functions for the task reward (V_R) and for C (V_C); each is fitted on returns
computed with its values before the fit, as in the TRPO code base the paper builds on.
"""
import dataclasses
import logging
import math
import time
from typing import Callable, Dict, List, NamedTuple, Optional, Tuple

from logo_agent.algo.guidance import BehaviorPolicyCost, DeltaSchedule, Discriminator, Projection
from logo_agent.algo.trpo import gae, trust_region_step, ValueFits
from logo_agent.core.config import AlgoConfig, GuidanceConfig
from logo_agent.core.demos import TERMINAL_NONE, TERMINAL_OTHER, TERMINAL_SUCCESS
from logo_agent.core.policies import OBS_EPS, Policy, RunningMeanStd, ValueNet
import numpy as np
import torch

LOG = logging.getLogger(__name__)


class Batch(NamedTuple):
    """Time-major rollout of N envs for T steps (arrays (T, N, ...))."""

    obs: torch.Tensor          # normalised s_t
    next_obs: torch.Tensor     # normalised true s_{t+1} (final observation at episode end)
    raw_obs: np.ndarray        # un-normalised s_t (for pi_b and the projection)
    actions: torch.Tensor      # (T, N) long or (T, N, act_dim)
    log_probs: torch.Tensor    # log pi(a_t|s_t) of the collecting policy
    rewards: torch.Tensor      # training-env reward r_t
    terminated: torch.Tensor   # bool
    truncated: torch.Tensor    # bool (time limit)
    #: bool, terminated with the env's ``info['is_success']`` (the robot reached its goal);
    #: None: the env reports no success (every termination is a failure, as in MuJoCo).
    succeeded: Optional[torch.Tensor] = None

    @property
    def size(self) -> int:
        return int(self.rewards.numel())

    def flat(self, x: torch.Tensor) -> torch.Tensor:
        t, n = self.rewards.shape
        return x.reshape(t * n, *x.shape[2:])


class Collected(NamedTuple):
    """What one ``collect()`` returns: a batch and the returns that count for delta_k."""

    batch: Batch
    episode_returns: List[float]


Collect = Callable[[], Collected]


class IterationResult(NamedTuple):
    batches: Tuple[Batch, ...]   # every batch the iteration collected (environment steps)
    train_return: float          # mean of the first batch's episode returns (NaN if none)
    train_episodes: int
    delta_k: float               # guidance trust region used (0: no guidance step)
    stats: Dict[str, float]


def _mean_return(returns: List[float]) -> float:
    return float(np.mean(returns)) if returns else math.nan


def _reexpress_inputs(layer: torch.nn.Linear, scale: np.ndarray, shift: np.ndarray) -> None:
    """Make ``layer`` on x' compute what it computed on x = scale * x' + shift (first columns)."""
    n = len(scale)
    with torch.no_grad():
        w = layer.weight
        s = torch.as_tensor(scale, dtype=w.dtype)
        b = torch.as_tensor(shift, dtype=w.dtype)
        layer.bias.add_(w[:, :n] @ b)
        w[:, :n].mul_(s)


def _terminal_outcomes(batch: Batch) -> Tuple[torch.Tensor, torch.Tensor]:
    """(T, N) masks: terminated in a success, terminated otherwise."""
    succeeded = (batch.succeeded if batch.succeeded is not None
                 else torch.zeros_like(batch.terminated))
    success = batch.terminated & succeeded
    return success, batch.terminated & ~success


def _episode_outcomes(batch: Batch) -> Tuple[int, int, int]:
    """Count the batch's episodes: (terminated in a success, otherwise, ended at all).

    Ended: terminated, or truncated by the time limit. The cut at the batch's last step,
    where the rollout marks every running episode truncated, does not end one.
    """
    success, other = _terminal_outcomes(batch)
    ended = batch.terminated.clone()
    ended[:-1] |= batch.truncated[:-1]
    return int(torch.count_nonzero(success)), int(torch.count_nonzero(other)), \
        int(torch.count_nonzero(ended))


def _normalize(adv: torch.Tensor) -> torch.Tensor:
    return (adv - adv.mean()) / (adv.std() + 1e-8)


class Learner:
    """Policy pi_theta, value nets V_R and V_C, and the guidance source of one experiment."""

    def __init__(self, obs_dim: int, action_dim: int, discrete: bool, algo: AlgoConfig,
                 guidance: GuidanceConfig, obs_rms: RunningMeanStd,
                 behavior: Optional[BehaviorPolicyCost] = None,
                 demonstrations: Optional[tuple] = None, seed: int = 0,
                 action_bounds: Optional[Tuple[np.ndarray, np.ndarray]] = None) -> None:
        self.algo = algo
        self.seed = int(seed)
        #: (low, high) of a Box action space: what B sees of the policy's actions.
        self.action_bounds = action_bounds
        self.guidance = guidance
        self.dtype = algo.torch_dtype
        self.discrete = discrete
        self.obs_rms = obs_rms
        self.policy = Policy(obs_dim, action_dim, discrete, algo.hidden, algo.activation,
                             algo.log_std_init).to(self.dtype)
        self.value_reward = ValueNet(obs_dim, algo.hidden, algo.activation).to(self.dtype)
        self.value_cost = ValueNet(obs_dim, algo.hidden, algo.activation).to(self.dtype)
        self.projection = Projection(guidance.projection, obs_dim)
        self.behavior = behavior
        self.discriminator: Optional[Discriminator] = None
        self.demos = None
        #: The demonstrations' episodes that terminated in a success (s_a+), otherwise
        #: (s_a-), and that ended at all (the marked ends), for B's absorbing states.
        self.demo_absorbing = (0, 0, 0)
        if demonstrations is not None:
            obs, actions = demonstrations[:2]
            self.demos = (np.asarray(obs, dtype=np.float64), actions)
            terminals = demonstrations[2] if len(demonstrations) > 2 else None
            # Without the demonstrations' episode ends B cannot learn s_a (the trainer
            # refuses that combination for the algorithms that use B).
            absorbing = guidance.absorbing and terminals is not None
            if absorbing:
                terminals = np.asarray(terminals).reshape(-1)
                self.demo_absorbing = (int(np.count_nonzero(terminals == TERMINAL_SUCCESS)),
                                       int(np.count_nonzero(terminals == TERMINAL_OTHER)),
                                       int(np.count_nonzero(terminals != TERMINAL_NONE)))
            self.discriminator = Discriminator(self.projection.dim, action_dim, discrete,
                                               guidance.discriminator_hidden,
                                               guidance.discriminator_lr,
                                               absorbing=absorbing).to(self.dtype)
        #: Statistics fixed for good (a policy fitted by behavior cloning under them).
        self.normalizer_frozen = False
        #: Iterations run (DAPG's k).
        self.iterations_done = 0
        self.schedule = DeltaSchedule(guidance.delta_0, guidance.alpha, guidance.k_delta,
                                      guidance.floor, guidance.window)

    # ----------------------------------------------------------------------------- helpers
    def _demo_tensors(self):
        """Demonstrations as discriminator inputs: o(s) normalised like the policy's o(s)."""
        obs, actions = self.demos
        proj = self.projection.indices
        rms = self.obs_rms
        x = (obs - rms.mean[proj]) / np.sqrt(rms.var[proj] + OBS_EPS)
        if rms.clip is not None:  # as the policy's samples are (RunningMeanStd.normalize)
            x = np.clip(x, -rms.clip, rms.clip)
        a = torch.as_tensor(actions)
        a = a.long() if self.discrete else a.to(self.dtype)
        return torch.as_tensor(x, dtype=self.dtype), a

    def _advantages(self, batch: Batch, rewards: torch.Tensor, value_net: ValueNet):
        with torch.no_grad():
            values = value_net(batch.obs)
            next_values = value_net(batch.next_obs)
        adv, ret = gae(rewards, values, next_values, batch.terminated, batch.truncated,
                       self.algo.gamma, self.algo.gae_lambda)
        return batch.flat(adv), batch.flat(ret)

    def _step(self, batch: Batch, advantages: torch.Tensor, max_kl: float,
              sample_log_probs: torch.Tensor, rule: Optional[str] = None,
              demonstrations: Optional[tuple] = None):
        if self.algo.normalize_advantages:
            advantages = _normalize(advantages)
        stride = self.algo.fisher_stride
        return trust_region_step(
            self.policy, batch.flat(batch.obs), batch.flat(batch.actions), advantages, max_kl,
            fisher_obs=batch.obs[::stride].flatten(0, 1) if stride > 1 else None,
            sample_log_probs=batch.flat(sample_log_probs), damping=self.algo.damping,
            cg_iters=self.algo.cg_iters, backtrack_iters=self.algo.backtrack_iters,
            backtrack_coeff=self.algo.line_search_backtrack, fvp_method=self.algo.fvp,
            rule=self.algo.line_search if rule is None else rule,
            demonstrations=demonstrations, direction_dtype=self.algo.torch_direction_dtype)

    def cost(self, batch: Batch) -> torch.Tensor:
        """C_{pi}(s, a) on a batch, shape (T, N) (Algorithm 1 lines 4-9, without training B)."""
        if self.behavior is not None:
            flat = self.behavior.cost(batch.flat(batch.log_probs),
                                      batch.raw_obs.reshape(batch.size, -1),
                                      batch.flat(batch.actions))
            return flat.reshape(batch.rewards.shape)
        if self.discriminator is None:
            raise RuntimeError('no guidance source: configure guidance.type')
        x, a = self.discriminator_inputs(batch)
        cost = self.discriminator.cost(x, a, self.guidance.discriminator_cost).reshape(
            batch.rewards.shape)
        return cost + self.absorbing_return(batch)

    def absorbing_return(self, batch: Batch) -> torch.Tensor:
        """Return what the absorbing states add to C at each step, shape (T, N).

        A terminated episode moves to s_a+ (success) or s_a- (otherwise) and stays there,
        paying its C at every later step: ``gamma C(s_a) / (1 - gamma)`` from the terminal
        step on (gamma = 1: the remaining steps up to the time limit are unknown, so one
        C(s_a)). Zero where the episode did not terminate, and everywhere without
        ``guidance.absorbing``. GAE sees this as the terminal step's cost (no bootstrap after
        termination), which equals bootstrapping with V_C(s_a) = C(s_a) / (1 - gamma).
        """
        zero = torch.zeros(batch.rewards.shape, dtype=self.dtype)
        if self.discriminator is None or not self.discriminator.absorbing:
            return zero
        gamma = self.algo.gamma
        tail = gamma / (1.0 - gamma) if gamma < 1.0 else 1.0
        c_success, c_other = self.discriminator.absorbing_costs(
            self.guidance.discriminator_cost)
        success, other = _terminal_outcomes(batch)
        return zero + tail * (c_success * success.to(self.dtype) +
                              c_other * other.to(self.dtype))

    def discriminator_inputs(self, batch: Batch) -> Tuple[torch.Tensor, torch.Tensor]:
        """(o(s), a) of the policy's samples as B sees them.

        Gaussian actions are clipped to the action space first, as the env applied them:
        demonstrations only hold actions inside it, so B could otherwise tell the policy's
        samples apart by an out-of-range action alone, which no policy can stop sampling.
        """
        a = batch.flat(batch.actions)
        if self.action_bounds is not None and not self.discrete:
            low, high = (torch.as_tensor(b, dtype=a.dtype) for b in self.action_bounds)
            a = torch.clamp(a, low, high)
        return self.projection(batch.flat(batch.obs)), a

    def train_discriminator(self, batch: Batch) -> Dict[str, float]:
        demo_x, demo_a = self._demo_tensors()
        x, a = self.discriminator_inputs(batch)
        return self.discriminator.train_step(
            demo_x, demo_a, x, a, self.guidance.discriminator_updates,
            demo_absorbing=self.demo_absorbing, policy_absorbing=_episode_outcomes(batch))

    # ------------------------------------------------------------------------ the update
    def update(self, batch: Batch, delta_k: Optional[float] = None) -> Dict[str, float]:
        """Run this learner's algorithm on the given ``batch`` (every collect returns it).

        ``delta_k`` fixes the guidance trust region (LOGO) instead of the schedule.
        """
        return ALGORITHMS[self.algo.name].iteration(
            self, lambda: Collected(batch, []), delta_k).stats

    # ------------------------------------------------------------ observation normaliser
    @property
    def normalizer_updates(self) -> bool:
        """True when the observation statistics follow the data (between iterations)."""
        return self.algo.normalize_obs and not self.normalizer_frozen

    def warm_up_normalizer(self, raw_obs: np.ndarray) -> None:
        """Set the statistics from observations of the initial policy, before any update.

        pi_0 is an arbitrary initialisation, so its inputs are simply rescaled (no
        re-expression): the first layer then sees unit-scale inputs from iteration 0 on.
        """
        if self.normalizer_updates:
            self.obs_rms.update(np.asarray(raw_obs).reshape(-1, self.obs_rms.dim))

    def refresh_normalizer(self, batch: Batch) -> Batch:
        """Fold ``batch`` into the statistics without changing any network's function.

        Called once per iteration, right after D_{pi_k} is collected and before either trust-
        region step. The statistics move from (mu, sigma) to (mu', sigma'); the first layer of
        the policy, of V_R, V_C and of B is re-expressed so that its output on every raw
        observation stays the same: ``x = (sigma' / sigma) x' + (mu' - mu) / sigma``, so
        ``W x + b = (W diag(sigma' / sigma)) x' + (b + W (mu' - mu) / sigma)``. pi_k is the
        same policy before and after (its log-probabilities in the batch stay valid), both
        steps then work in the new coordinates, and pi_{k+1} is used with exactly the
        normalisation its KL bound was computed on. Exact except where ``algorithm.obs_clip``
        is set and active. Returns the batch normalised with the new statistics.
        """
        if not self.normalizer_updates:
            return batch
        rms = self.obs_rms
        old_mean, old_std = rms.mean.copy(), np.sqrt(rms.var + OBS_EPS)
        rms.update(batch.raw_obs.reshape(batch.size, -1))
        new_std = np.sqrt(rms.var + OBS_EPS)
        scale, shift = new_std / old_std, (rms.mean - old_mean) / old_std
        for net in (self.policy.net, self.value_reward.net, self.value_cost.net):
            _reexpress_inputs(net[0], scale, shift)
        if self.discriminator is not None:
            idx = self.projection.indices
            _reexpress_inputs(self.discriminator.net[0], scale[idx], shift[idx])
            # s_a keeps its raw point: x' = (x - shift) / scale in the new coordinates.
            d = self.discriminator
            d.absorbing_obs.copy_((d.absorbing_obs - torch.as_tensor(shift[idx])) /
                                  torch.as_tensor(scale[idx]))
        # s_{t+1} was normalised with the old statistics: map it, as the nets were.
        x_next = batch.next_obs.detach().numpy() * old_std + old_mean
        return batch._replace(
            obs=torch.as_tensor(rms.normalize(batch.raw_obs), dtype=self.dtype),
            next_obs=torch.as_tensor(rms.normalize(x_next), dtype=self.dtype))

    # ------------------------------------------------------------------ behavior cloning
    def behavior_cloning(self, epochs: int, lr: float, batch_size: int, seed: int = 0,
                         std: str = 'fit') -> float:
        """Fit pi_theta to the (full-state) demonstrations; return the final minibatch loss.

        ``std`` (``algorithm.bc_std``) decides a Gaussian policy's std: ``fit`` learns it with
        the mean by maximum likelihood; ``keep`` leaves it as it is and ``demonstrations``
        sets it to the demonstrations' per-dimension action spread (mjrl's BC
        ``set_variance_with_data``), both then fitting the mean alone by squared error
        (mjrl's ``MSE`` loss). A categorical policy is always fitted by maximum likelihood.
        """
        obs, actions = self.demos
        if self.algo.normalize_obs:  # the policy is fitted under the demonstrations' statistics
            self.obs_rms.update(obs)
        self.normalizer_frozen = True
        x = torch.as_tensor(self.obs_rms.normalize(obs), dtype=self.dtype)
        a = torch.as_tensor(actions)
        a = a.long() if self.discrete else a.to(self.dtype)
        params = list(self.policy.parameters())
        mean_only = not self.discrete and std != 'fit'
        if mean_only:
            if std == 'demonstrations':
                spread = np.std(np.asarray(actions, dtype=np.float64), axis=0) + 1e-12
                with torch.no_grad():
                    self.policy.log_std.copy_(torch.as_tensor(np.log(spread)))
            params = list(self.policy.net.parameters())
        opt = torch.optim.Adam(params, lr=lr)
        gen = torch.Generator().manual_seed(seed)
        loss = torch.tensor(0.0)
        for _ in range(epochs):
            perm = torch.randperm(x.shape[0], generator=gen)
            for start in range(0, x.shape[0], batch_size):
                idx = perm[start:start + batch_size]
                if mean_only:
                    loss = (self.policy.net(x[idx]) - a[idx]).pow(2).mean()
                else:
                    loss = -self.policy.log_prob(x[idx], a[idx]).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
        return float(loss.item())

    # ----------------------------------------------------------------------- persistence
    def state_dict(self) -> Dict[str, object]:
        state = {'value_reward': self.value_reward.state_dict(),
                 'value_cost': self.value_cost.state_dict(),
                 'schedule': self.schedule.state_dict(), 'iterations': self.iterations_done,
                 'normalizer_frozen': self.normalizer_frozen}
        if self.discriminator is not None:
            state['discriminator'] = self.discriminator.state_dict()
            state['discriminator_optimizer'] = self.discriminator.optimizer.state_dict()
        return state

    def load_state_dict(self, state: Dict[str, object]) -> None:
        self.value_reward.load_state_dict(state['value_reward'])
        self.value_cost.load_state_dict(state['value_cost'])
        self.schedule.load_state_dict(state['schedule'])
        self.iterations_done = int(state.get('iterations', self.schedule.iteration))
        self.normalizer_frozen = bool(state.get('normalizer_frozen', False))
        if self.discriminator is not None and 'discriminator' in state:
            self.discriminator.load_state_dict(state['discriminator'])
            self.discriminator.optimizer.load_state_dict(state['discriminator_optimizer'])


# ---------------------------------------------------------------------------- the algorithms
def _collect(learner: Learner, collect: Collect) -> Tuple[Collected, Batch]:
    """Collect D_{pi_k} and fold it into the observation statistics (between iterations)."""
    data = collect()
    return data, learner.refresh_normalizer(data.batch)


def _step_stats(prefix: str, info) -> Dict[str, float]:
    return {f'{prefix}_accepted': float(info.accepted), f'{prefix}_kl': info.kl,
            f'{prefix}_gain': info.improvement, f'{prefix}_step_fraction': info.step_fraction}


def _discriminator_stats(learner: Learner, batch: Batch) -> Dict[str, float]:
    d = learner.train_discriminator(batch)
    return {'discriminator_loss': d['loss'], 'discriminator_accuracy': d['accuracy']}


def _result(batches, first: Collected, delta_k: float, stats: Dict[str, float], t0: float
            ) -> IterationResult:
    stats['update_time'] = time.perf_counter() - t0
    # -log pi_k(a|s) averaged over the batch pi_k collected: an unbiased estimate of pi_k's
    # entropy [nats] on the states it visits. A discrete policy near log(n) is near uniform,
    # and its argmax and sampled actions then behave differently.
    stats['policy_entropy'] = float(-first.batch.log_probs.mean())
    return IterationResult(tuple(batches), _mean_return(first.episode_returns),
                           len(first.episode_returns), delta_k, stats)


def logo_iteration(learner: Learner, collect: Collect, delta_k: Optional[float] = None
                   ) -> IterationResult:
    """One iteration k of LOGO: Algorithm 1 of the paper, line by line.

    ====  ==========================================================================
    3     ``collect()``: D_{pi_k}, with pi_k's log-probabilities; the observation statistics
          take it in now (``Learner.refresh_normalizer``: the nets are re-expressed, pi_k
          is unchanged) and stay fixed through both trust-region steps
    4-9   C_{pi_k}: ``log pi_k - log pi_b(o(s))`` (known pi_b: ``BehaviorPolicyCost``), or
          the discriminator B trained one round on D vs D_{pi_k} and C from B
          (``guidance.discriminator_cost``); B sees (o(s), a)
    10    g_k from the GAE advantage of the task reward under V_R; F_k on D_{pi_k}
    11    theta_{k+1/2} = theta_k + sqrt(2 delta / g^T F^-1 g) F^-1 g (``trust_region_step``,
          max_kl = ``algorithm.max_kl``, line search ``algorithm.line_search``)
    12    delta_k from ``DeltaSchedule`` on this iteration's average return (``delta_k`` given:
          that value instead)
    13    h_k from the advantage of C under V_C, on D_{pi_k} reused (``guidance.batch:
          reuse``: importance weights pi / pi_k, the authors' code) or on a fresh
          D_{pi_{k+1/2}} (``fresh``, Algorithm 1 as written); L_k at theta_{k+1/2}
    14    theta_{k+1} = theta_{k+1/2} - sqrt(2 delta_k / h^T L^-1 h) L^-1 h: the trust-region
          step (radius delta_k around pi_{k+1/2}) maximising the surrogate of -A_C
    --    V_R and V_C fitted to the returns, each from when its advantage is taken, on its
          own thread beside the steps with ``algorithm.overlap_value_fits`` (the same numbers)
    ====  ==========================================================================

    C depends on neither theta_{k+1/2} nor the improvement step (pi_k's log-probabilities and
    B are fixed once line 7 is done), and delta_k only on the batch's returns. So on a reused
    batch lines 12-13's C, A_C and the start of V_C's fit come before line 11: V_C is fitted
    beside both steps instead of after the first, with the same numbers.
    """
    t0 = time.perf_counter()
    cfg, stats = learner.algo, {}
    data, batch = _collect(learner, collect)                             # line 3
    batches = [batch]
    if learner.discriminator is not None:                                # line 7
        stats.update(_discriminator_stats(learner, batch))
    adv_r, ret_r = learner._advantages(batch, batch.rewards, learner.value_reward)  # line 10
    with _value_fits(learner) as fits:
        fits.start('value_loss', learner.value_reward, batch.flat(batch.obs), ret_r)
        if delta_k is None:                                              # line 12
            delta_k = learner.schedule.step(_mean_return(data.episode_returns))
        guide = None
        if delta_k > 0.0 and learner.guidance.batch == 'reuse':
            # C, A_C and V_C's fit need nothing from the improvement step: start the fit now.
            guide = batch
            adv_c = _guidance_advantage(learner, guide, fits, stats)     # lines 5 / 8, 13
        stats.update(_step_stats('improve', learner._step(batch, adv_r, cfg.max_kl,
                                                          batch.log_probs)))  # line 11
        if delta_k > 0.0:
            if guide is None:                                            # D_{pi_{k+1/2}}
                guide = collect().batch
                batches.append(guide)
                adv_c = _guidance_advantage(learner, guide, fits, stats)
            stats.update(_step_stats('guide', learner._step(guide, -adv_c, delta_k,
                                                            guide.log_probs)))  # line 14
    stats.update(fits.losses)
    return _result(batches, data, delta_k, stats, t0)


def _guidance_advantage(learner: Learner, guide: Batch, fits: ValueFits,
                        stats: Dict[str, float]) -> torch.Tensor:
    """A_C on ``guide`` under V_C (its fit to the returns of C started); stats['cost_mean']."""
    cost = learner.cost(guide)
    adv_c, ret_c = learner._advantages(guide, cost, learner.value_cost)
    fits.start('cost_value_loss', learner.value_cost, guide.flat(guide.obs), ret_c)
    stats['cost_mean'] = float(cost.mean())
    return adv_c


def _improve_on(learner: Learner, batch: Batch, rewards: torch.Tensor,
                demonstrations: Optional[tuple] = None, rule: Optional[str] = None
                ) -> Dict[str, float]:
    """Take the policy-improvement step on ``rewards`` and fit V_R (shared by the baselines)."""
    cfg = learner.algo
    adv, ret = learner._advantages(batch, rewards, learner.value_reward)
    with _value_fits(learner) as fits:
        fits.start('value_loss', learner.value_reward, batch.flat(batch.obs), ret)
        stats = _step_stats('improve', learner._step(batch, adv, cfg.max_kl, batch.log_probs,
                                                     rule, demonstrations))
    stats.update(fits.losses)
    return stats


def _value_fits(learner: Learner) -> ValueFits:
    cfg = learner.algo
    return ValueFits(cfg.overlap_value_fits, cfg.value_iters, cfg.value_l2)


def trpo_iteration(learner: Learner, collect: Collect, delta_k: Optional[float] = None
                   ) -> IterationResult:
    """TRPO (Schulman et al. 2015) on the environment reward; also BC-TRPO after its setup."""
    t0 = time.perf_counter()
    data, batch = _collect(learner, collect)
    stats = _improve_on(learner, batch, batch.rewards)
    return _result([batch], data, 0.0, stats, t0)


def bc_iteration(learner: Learner, collect: Collect, delta_k: Optional[float] = None
                 ) -> IterationResult:
    """Behavior cloning: the policy fitted at setup is only run (the batch is for the log)."""
    t0 = time.perf_counter()
    data, batch = _collect(learner, collect)
    return _result([batch], data, 0.0, {}, t0)


def _discriminator_reward(learner: Learner, batch: Batch) -> torch.Tensor:
    """GAIL / POfD reward -C, the absorbing state's share included (``Learner.cost``)."""
    return -learner.cost(batch)


def gail_iteration(learner: Learner, collect: Collect, delta_k: Optional[float] = None
                   ) -> IterationResult:
    """GAIL (Ho & Ermon 2016): one discriminator round, then TRPO on the reward -C only."""
    t0 = time.perf_counter()
    data, batch = _collect(learner, collect)
    stats = _discriminator_stats(learner, batch)
    stats.update(_improve_on(learner, batch, _discriminator_reward(learner, batch)))
    return _result([batch], data, 0.0, stats, t0)


def pofd_iteration(learner: Learner, collect: Collect, delta_k: Optional[float] = None
                   ) -> IterationResult:
    """Run POfD (Kang et al. 2018): TRPO on r + lambda (-C), lambda ``algorithm.pofd_lambda``."""
    t0 = time.perf_counter()
    data, batch = _collect(learner, collect)
    stats = _discriminator_stats(learner, batch)
    rewards = batch.rewards + learner.algo.pofd_lambda * _discriminator_reward(learner, batch)
    stats.update(_improve_on(learner, batch, rewards))
    return _result([batch], data, 0.0, stats, t0)


def dapg_iteration(learner: Learner, collect: Collect, delta_k: Optional[float] = None
                   ) -> IterationResult:
    """DAPG (Rajeswaran et al. 2018, section 4.2, as mjrl's ``DAPG`` runs it), after BC.

    The normalised natural policy gradient: theta += sqrt(2 delta / g^T F^-1 g) F^-1 g with
    delta = ``algorithm.max_kl`` and no line search, on the augmented gradient (their eq. 6)
    ``g = sum_{rho_pi} grad log pi(a|s) A(s, a) + sum_{rho_D} grad log pi(a|s) w``, A the GAE
    advantage of this batch normalised to zero mean and unit spread, and
    ``w = lambda_0 lambda_1^k`` (k the iteration) over the full-state demonstrations D; F on
    the policy's samples. mjrl's step size s is this delta = s / 2 (its alpha =
    sqrt(s / g^T F^-1 g)); its overall factors on g (1e-2, the sample count) cancel in the
    normalised step.
    """
    t0 = time.perf_counter()
    cfg = learner.algo
    data, batch = _collect(learner, collect)
    weight = cfg.dapg_lambda_0 * cfg.dapg_lambda_1 ** learner.iterations_done
    demo_x, demo_a = learner._demo_tensors()
    stats = _improve_on(learner, batch, batch.rewards, (demo_x, demo_a, weight), rule='none')
    stats['dapg_weight'] = weight
    learner.iterations_done += 1
    return _result([batch], data, 0.0, stats, t0)


def no_setup(learner: Learner) -> Dict[str, float]:
    return {}


def bc_setup(learner: Learner) -> Dict[str, float]:
    """Fit pi_theta to the (full-state) demonstrations, the std as ``algorithm.bc_std`` says."""
    a = learner.algo
    loss = learner.behavior_cloning(a.bc_epochs, a.bc_lr, a.bc_batch_size, learner.seed,
                                    a.bc_std_mode)
    LOG.info('behavior cloning (std: %s): final loss %.4f', a.bc_std_mode, loss)
    return {'bc_loss': loss}


@dataclasses.dataclass(frozen=True)
class Algorithm:
    setup: Callable[[Learner], Dict[str, float]]
    iteration: Callable[..., IterationResult]


ALGORITHMS: Dict[str, Algorithm] = {
    'logo': Algorithm(no_setup, logo_iteration),
    'trpo': Algorithm(no_setup, trpo_iteration),
    'bc': Algorithm(bc_setup, bc_iteration),
    'bc_trpo': Algorithm(bc_setup, trpo_iteration),
    'gail': Algorithm(no_setup, gail_iteration),
    'pofd': Algorithm(no_setup, pofd_iteration),
    'dapg': Algorithm(bc_setup, dapg_iteration),
}
