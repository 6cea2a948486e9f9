"""LOGO's policy-guidance ingredients (paper, section 5 and appendix E, Algorithm 1).

* ``Projection``: the censoring map o(s) of section 5.1, an index list into the observation.
* ``BehaviorPolicyCost``: C(s, a) = log pi(a|s) - log pi_b(a|o(s)) for a known behavior policy
  (Algorithm 1 line 5, with the projected input of section 5.1).
* ``Discriminator``: B(s, a) in [0, 1] trained on demonstrations (label 1) vs the policy's
  samples (label 0) by the GAN objective (eq. "descriminator"); C(s, a) = -log B(s, a)
  (Algorithm 1 lines 7-8). Its input is (o(s), a), so censored demonstrations work.
* ``DeltaSchedule``: the guidance trust region delta_k (appendix "Implementation Details").
"""
import dataclasses
from typing import Dict, List, Optional, Sequence, Tuple

from logo_agent.core.policies import mlp, Policy, RunningMeanStd
import numpy as np
import torch
from torch import nn


class Projection:
    """o(s): keep the observation entries ``indices`` (None keeps all)."""

    def __init__(self, indices: Optional[Sequence[int]], obs_dim: int) -> None:
        self.obs_dim = int(obs_dim)
        if indices is None:
            self.indices = list(range(self.obs_dim))
        else:
            self.indices = [int(i) for i in indices]
            bad = [i for i in self.indices if not 0 <= i < self.obs_dim]
            if bad or not self.indices:
                raise ValueError(f'guidance.projection indices {bad or "[]"} are outside '
                                 f'0..{self.obs_dim - 1} of the observation')
        self._index = np.asarray(self.indices, dtype=np.int64)

    @property
    def dim(self) -> int:
        return len(self.indices)

    def __call__(self, obs):
        if isinstance(obs, torch.Tensor):
            return obs[..., torch.as_tensor(self._index)]
        return np.asarray(obs)[..., self._index]


class BehaviorPolicyCost:
    """C(s, a) = log pi(a|s) - log pi_b(a|o(s)) with a known behavior policy pi_b.

    ``pi_b`` sees the projected raw observation, normalised with its own checkpoint's running
    statistics, exactly as it did when it was trained. Its log-probabilities are clipped below
    at ``min_log_prob`` so that one impossible action cannot dominate the batch; for a
    Gaussian pi_b each action dimension's log-density is clipped before they are summed, so
    one dimension far from pi_b saturates only its own term and the others keep their
    gradient in C (clipping the sum would make C flat in every dimension at once).
    """

    def __init__(self, behavior: Policy, behavior_rms: RunningMeanStd, projection: Projection,
                 min_log_prob: float = -50.0) -> None:
        if behavior_rms.dim != projection.dim:
            raise ValueError(f'behavior policy observes {behavior_rms.dim} values but '
                             f'guidance.projection keeps {projection.dim}')
        self.behavior = behavior
        self.rms = behavior_rms
        self.projection = projection
        self.min_log_prob = float(min_log_prob)

    def behavior_log_prob(self, raw_obs: np.ndarray, actions: torch.Tensor) -> torch.Tensor:
        dtype = next(self.behavior.parameters()).dtype
        x = torch.as_tensor(self.rms.normalize(self.projection(raw_obs)), dtype=dtype)
        with torch.no_grad():
            dist = self.behavior.distribution(x)
            if self.behavior.discrete:
                return dist.log_prob(actions.long().reshape(-1)).clamp_min(self.min_log_prob)
            return dist.log_prob(actions.to(dtype)).clamp_min(self.min_log_prob).sum(-1)

    def cost(self, policy_log_prob: torch.Tensor, raw_obs: np.ndarray,
             actions: torch.Tensor) -> torch.Tensor:
        blp = self.behavior_log_prob(raw_obs, actions).to(policy_log_prob.dtype)
        return policy_log_prob.detach() - blp


#: Absorbing states of the discriminator: after a success, after any other termination.
ABSORBING_KINDS = 2


def _cost_from_logit(x: torch.Tensor, form: str) -> torch.Tensor:
    """C from x = logit(B) in the given form (see ``Discriminator.cost``)."""
    if form == 'neg_log_b':
        return nn.functional.softplus(-x)
    if form == 'log_one_minus_b':
        return -nn.functional.softplus(x)
    if form == 'logit':
        return -x
    raise ValueError(f'unknown discriminator cost form {form!r}')


def policy_absorbing_scale(demo_absorbing: Sequence[int], demo_samples: int,
                           policy_absorbing: Sequence[int], policy_samples: int) -> float:
    """Weight of the policy's absorbing samples: min(1, L_pi / L_demo), L the mean episode length.

    One absorbing sample per ended episode makes B compare how often per sample each side
    reaches s_a: the occupancy DAC matches, and with it the demonstrators' pace. A policy
    whose episodes are shorter than the demonstrations' (it reaches the goal sooner than
    sub-optimal demonstrators) would make s_a+ look policy-like by that alone, and reaching
    the goal would start to cost. Its absorbing samples are weighted down as if its episodes
    were as long as the demonstrations', so B*(s_a) then compares the share of each side's
    episodes that end in s_a. A slower policy keeps weight 1: it still learns that the
    demonstrators end their episodes sooner. Counts are (success, other, episodes ended).
    """
    demo_episodes, policy_episodes = demo_absorbing[2], policy_absorbing[2]
    if demo_episodes <= 0 or policy_episodes <= 0:
        return 1.0
    demo_length = demo_samples / demo_episodes
    policy_length = policy_samples / policy_episodes
    return min(1.0, policy_length / demo_length)


class Discriminator(nn.Module):
    """B(o(s), a) = P(sample comes from the demonstrations); 128x128 tanh MLP + sigmoid.

    Inputs: the projected observation normalised with the learner's running statistics (the
    same transform for demonstrations and policy samples) and the action (one-hot when
    discrete). Trained by Adam on the binary cross-entropy of eq. "descriminator".

    ``absorbing``: two more input columns flag the absorbing states a terminated episode
    moves to and stays in (Discriminator-Actor-Critic, Kostrikov et al. 2019): s_a+ after
    a success (the env's ``is_success``: a robot at its goal) and s_a- after any other
    termination (a collision, leaving the boundary, a walker falling). DAC has one absorbing
    state; a goal task ends in two different ones, and with one shared state, demonstrations
    that always end at their goal would make every ending look demonstrator-like, leaving
    the boundary included. Real samples carry flags (0, 0); s_a+ is ``absorbing_obs`` with
    (1, 0), s_a- with (0, 1), both with a zero action. B learns them like any state, from how
    often each side ends in them (one absorbing sample per terminated episode, the policy's
    never counted faster than the demonstrators' pace: ``policy_absorbing_scale``), and
    their cost enters the returns: see ``Learner.cost``.
    """

    def __init__(self, obs_dim: int, action_dim: int, discrete: bool,
                 hidden: Sequence[int] = (128, 128), lr: float = 3e-4,
                 absorbing: bool = False) -> None:
        super().__init__()
        self.discrete = discrete
        self.action_dim = int(action_dim)
        self.obs_dim = int(obs_dim)
        self.absorbing = bool(absorbing)
        #: Normalised observation columns of s_a (kept at the same raw point when the
        #: learner re-expresses the first layer for new observation statistics).
        absorbing_obs = torch.zeros(self.obs_dim, dtype=torch.float64)
        if self.absorbing:  # saved with B (a resumed run keeps s_a where it was)
            self.register_buffer('absorbing_obs', absorbing_obs)
        else:
            self.absorbing_obs = absorbing_obs
        self.net = mlp(obs_dim + ABSORBING_KINDS * int(self.absorbing) + action_dim, 1,
                       hidden, 'tanh')
        # Start from B = 0.5 everywhere (as the authors' discriminator): otherwise the random
        # initial logits, not what was learned, dominate the normalised advantage of C.
        with torch.no_grad():
            self.net[-1].weight.mul_(0.1)
            self.net[-1].bias.zero_()
        self.optimizer = torch.optim.Adam(self.parameters(), lr=lr)

    def _inputs(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        if self.discrete:
            actions = nn.functional.one_hot(actions.long().reshape(-1), self.action_dim)
        parts = [obs]
        if self.absorbing:
            parts.append(torch.zeros(obs.shape[0], ABSORBING_KINDS, dtype=obs.dtype))
        parts.append(actions.to(obs.dtype).reshape(obs.shape[0], -1))
        return torch.cat(parts, -1)

    def logits(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return self.net(self._inputs(obs, actions)).squeeze(-1)

    def absorbing_logits(self) -> torch.Tensor:
        """Return logit B of (s_a+, s_a-), shape (2,); needs ``absorbing``."""
        if not self.absorbing:
            raise RuntimeError('this discriminator has no absorbing state')
        dtype = self.net[0].weight.dtype
        obs = self.absorbing_obs.to(dtype).expand(ABSORBING_KINDS, -1)
        x = torch.cat([obs, torch.eye(ABSORBING_KINDS, dtype=dtype),
                       torch.zeros(ABSORBING_KINDS, self.action_dim, dtype=dtype)], -1)
        return self.net(x).squeeze(-1)

    def absorbing_costs(self, form: str = 'neg_log_b') -> Tuple[float, float]:
        """C(s_a+), C(s_a-) in the given ``form`` (see ``cost``)."""
        with torch.no_grad():
            success, other = _cost_from_logit(self.absorbing_logits(), form).tolist()
        return success, other

    def cost(self, obs: torch.Tensor, actions: torch.Tensor, form: str = 'neg_log_b'
             ) -> torch.Tensor:
        """Compute the guidance cost C(s, a) from B, stably from the logit x = logit(B).

        * ``neg_log_b``: ``-log B = softplus(-x)`` >= 0 (paper, appendix E);
        * ``log_one_minus_b``: ``log(1 - B) = -softplus(x)`` <= 0 (the authors' code, which
          maximises -log D with D = 1 - B the probability of "policy sample");
        * ``logit``: ``log((1 - B) / B) = -x``, the estimate of log(rho_pi / rho_b) itself.

        At the optimum B* = rho_b / (rho_b + rho_pi) all three decrease in rho_b / rho_pi and
        differ by a state-action dependent positive transform; they differ in sign, which
        matters when episodes terminate: a cost that is always positive is minimised by
        ending episodes early, one that is always negative acts as a survival bonus. Choose
        by what termination means in the task: where it means failure (a MuJoCo walker
        falling), ``log_one_minus_b``; where it means success (a robot reaching its
        waypoint), ``neg_log_b``, or the survival bonus pays the agent to avoid the goal.
        """
        with torch.no_grad():
            return _cost_from_logit(self.logits(obs, actions), form)

    def gail_reward(self, obs: torch.Tensor, actions: torch.Tensor,
                    form: str = 'log_one_minus_b') -> torch.Tensor:
        """GAIL / POfD reward r(s, a) = -C(s, a) for the same ``form`` as ``cost``.

        ``log_one_minus_b`` gives the usual -log(1 - B) >= 0; ``neg_log_b`` gives log B <= 0.
        """
        return -self.cost(obs, actions, form)

    def train_step(self, demo_obs: torch.Tensor, demo_actions: torch.Tensor,
                   policy_obs: torch.Tensor, policy_actions: torch.Tensor,
                   updates: int = 1, demo_absorbing: Sequence[int] = (0, 0, 0),
                   policy_absorbing: Sequence[int] = (0, 0, 0)) -> Dict[str, float]:
        """Take ``updates`` full-batch Adam steps on the BCE; returns loss and accuracy.

        ``demo_absorbing`` / ``policy_absorbing``: (success, other, episodes): how many of
        each side's episodes ended in s_a+ and in s_a-, and how many ended at all (a timeout
        ends one in neither). Each ended-in-s_a episode adds one absorbing sample to its
        side, each side's loss being its mean; the policy's absorbing samples are weighted
        by ``policy_absorbing_scale`` (not below the demonstrators' pace).
        """
        bce = nn.functional.binary_cross_entropy_with_logits
        dtype = self.net[0].weight.dtype
        off = (0, 0, 0)
        d_abs = torch.as_tensor((demo_absorbing if self.absorbing else off)[:2], dtype=dtype)
        p_abs = torch.as_tensor((policy_absorbing if self.absorbing else off)[:2], dtype=dtype)
        use_absorbing = bool((d_abs + p_abs).sum() > 0)
        if use_absorbing:
            p_abs = p_abs * policy_absorbing_scale(demo_absorbing, demo_obs.shape[0],
                                                   policy_absorbing, policy_obs.shape[0])
        for _ in range(updates):
            d = self.logits(demo_obs, demo_actions)
            p = self.logits(policy_obs, policy_actions)
            d_sum = bce(d, torch.ones_like(d), reduction='sum')
            p_sum = bce(p, torch.zeros_like(p), reduction='sum')
            if use_absorbing:
                z = self.absorbing_logits()
                d_sum = d_sum + (d_abs * bce(z, torch.ones_like(z), reduction='none')).sum()
                p_sum = p_sum + (p_abs * bce(z, torch.zeros_like(z), reduction='none')).sum()
            loss = d_sum / (d.numel() + d_abs.sum()) + p_sum / (p.numel() + p_abs.sum())
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()
        with torch.no_grad():
            d = self.logits(demo_obs, demo_actions)
            p = self.logits(policy_obs, policy_actions)
            acc = 0.5 * ((d > 0).to(d.dtype).mean() + (p < 0).to(p.dtype).mean())
        return {'loss': float(loss.item()), 'accuracy': float(acc.item())}


@dataclasses.dataclass
class DeltaSchedule:
    """Guidance trust region delta_k (paper, appendix "Implementation Details").

    Start at ``delta_0``; for the first ``k_delta`` iterations (k <= k_delta, k counted from 0
    as in the authors' code) never decay; afterwards ``delta_k <- alpha delta_k`` whenever the
    iteration's average return exceeds the mean of the previous ``window`` (10) iterations'
    average returns. ``k_delta = -1`` never decays (constant delta_0, as -1 means in the
    authors' code). Once a decay takes delta_k to ``floor`` or below guidance stops for good
    (delta_k = 0): the authors clamp delta_k at 5e-7 and guide while it exceeds 6e-7, so
    their last guided delta_k is the last one above 6e-7, as here with ``floor = 6e-7``.
    ``step`` is called once per iteration (Algorithm 1 line 12) with the average return of
    the episodes pi_k collected, NaN when none finished (no decay check, and nothing enters
    the window). Unlike the authors' window, which starts with a 0, the first decay needs
    one real return in the window.
    """

    delta_0: float
    alpha: float
    k_delta: int
    floor: float = 6e-7
    window: int = 10
    delta: float = dataclasses.field(default=float('nan'))
    iteration: int = 0
    history: List[float] = dataclasses.field(default_factory=list)

    def __post_init__(self) -> None:
        if self.delta != self.delta:  # NaN: fresh schedule
            self.delta = float(self.delta_0)

    @property
    def active(self) -> bool:
        return self.delta > 0.0

    def step(self, average_return: float) -> float:
        k = self.iteration
        finite = average_return == average_return
        decays = self.k_delta >= 0 and k > self.k_delta
        if finite and decays and self.active and self.history:
            if average_return > float(np.mean(self.history[-self.window:])):
                decayed = self.alpha * self.delta
                self.delta = decayed if decayed > self.floor else 0.0
        if finite:
            self.history.append(float(average_return))
            self.history = self.history[-self.window:]
        self.iteration += 1
        return self.delta

    def state_dict(self) -> Dict[str, object]:
        return {'delta': self.delta, 'iteration': self.iteration, 'history': list(self.history)}

    def load_state_dict(self, state: Dict[str, object]) -> None:
        self.delta = float(state['delta'])
        self.iteration = int(state['iteration'])
        self.history = [float(x) for x in state['history']]
