"""Policy and value networks and running observation normalisation.

The paper (appendix "Implementation Details") parameterises the policy and the value functions
with a fully connected network of two hidden layers of 128 units and tanh activations.

Policy network layout (the contract other code, e.g. a numpy forward pass, relies on)::

    x = (obs - obs_rms.mean) / sqrt(obs_rms.var + 1e-8)   # clipped to +-obs_rms.clip if set
    h1 = tanh(net.0.weight @ x + net.0.bias)
    h2 = tanh(net.2.weight @ h1 + net.2.bias)
    out = net.4.weight @ h2 + net.4.bias

``state_dict`` keys: ``net.0.weight`` (128, obs_dim), ``net.0.bias`` (128,), ``net.2.weight``
(128, 128), ``net.2.bias`` (128,), ``net.4.weight`` (out, 128), ``net.4.bias`` (out,), and for
Box actions ``log_std`` (act_dim,). ``out`` is the logits of a categorical distribution over the
``n`` discrete actions, or the mean of a diagonal Gaussian whose standard deviation is
``exp(log_std)`` (state independent). The deterministic action is ``argmax(logits)`` or ``mean``.
The networks compute tanh as ``2 sigmoid(2x) - 1`` (:func:`tanh`, within 1.8e-7 of it in
float32): a numpy forward pass with ``np.tanh`` agrees to that rounding.
Observation normalisation is kept outside the network (``RunningMeanStd``) and stored next to it
in checkpoints as ``obs_rms``.

Exact derivatives of an ``mlp`` by hand (``mlp_trace``, ``mlp_jvp``, ``mlp_vjp``): the trust-
region step needs ``J v`` and ``J^T u`` (J the Jacobian of the output w.r.t. the parameters) at
one point many times, and the value fit the gradient of a squared error many times; keeping the
forward pass once and doing the few matrix products by hand costs about half what
``torch.func.jvp`` plus autograd do for the same numbers.
"""
import math
import os
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np
import torch
from torch import nn

#: The clip of checkpoints that record none (they were trained with +-10 on every input).
OBS_CLIP = 10.0
LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))
OBS_EPS = 1e-8


def limit_torch_threads() -> int:
    """Use one intra-op torch thread unless ``OMP_NUM_THREADS`` asks for more; return it.

    The networks are 128x128 MLPs on batches of 2048: extra threads buy nothing. Measured on
    the 2-core machine: two waypoint LOGO trainings side by side (a third job running) took
    10 s per iteration with torch's default thread count and 2 s with one thread each.
    """
    requested = os.environ.get('OMP_NUM_THREADS', '')
    threads = int(requested) if requested.isdigit() and int(requested) > 0 else 1
    torch.set_num_threads(threads)
    return threads


class RunningMeanStd:
    """Running mean and variance of observations (parallel algorithm of Chan et al.).

    ``normalize`` maps an observation to ``(obs - mean) / sqrt(var + 1e-8)``, clipped to
    ``[-clip, clip]`` when ``clip`` is set (``algorithm.obs_clip``). With the statistics
    never updated (``algorithm.normalize_obs: false``) and no clip, that is the raw
    observation up to 5e-9 relative rounding: what the authors' code feeds its networks.
    """

    def __init__(self, dim: int, clip: Optional[float] = None) -> None:
        self.mean = np.zeros(dim, dtype=np.float64)
        self.var = np.ones(dim, dtype=np.float64)
        self.count = 1e-4
        if clip is not None and not clip > 0.0:
            raise ValueError(f'observation clip must be > 0 or None, got {clip!r}')
        #: |normalised input| bound, or None: no clip.
        self.clip: Optional[float] = None if clip is None else float(clip)

    @property
    def dim(self) -> int:
        return int(self.mean.shape[0])

    def update(self, batch: np.ndarray) -> None:
        batch = np.asarray(batch, dtype=np.float64).reshape(-1, self.dim)
        if batch.shape[0] == 0:
            return
        batch_mean = batch.mean(axis=0)
        batch_var = batch.var(axis=0)
        batch_count = batch.shape[0]
        delta = batch_mean - self.mean
        total = self.count + batch_count
        new_mean = self.mean + delta * batch_count / total
        m2 = self.var * self.count + batch_var * batch_count
        m2 += np.square(delta) * self.count * batch_count / total
        self.mean, self.var, self.count = new_mean, m2 / total, float(total)

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        out = (np.asarray(obs, dtype=np.float64) - self.mean) / np.sqrt(self.var + OBS_EPS)
        return out if self.clip is None else np.clip(out, -self.clip, self.clip)

    def state_dict(self) -> Dict[str, torch.Tensor]:
        """mean, var, count and clip (inf: none) as float64 tensors."""
        clip = math.inf if self.clip is None else self.clip
        return {'mean': torch.as_tensor(self.mean.copy()), 'var': torch.as_tensor(self.var.copy()),
                'count': torch.tensor(self.count, dtype=torch.float64),
                'clip': torch.tensor(clip, dtype=torch.float64)}

    def load_state_dict(self, state: Dict[str, torch.Tensor]) -> None:
        mean = np.asarray(state['mean'], dtype=np.float64).reshape(-1)
        var = np.asarray(state['var'], dtype=np.float64).reshape(-1)
        if mean.shape != (self.dim,) or var.shape != (self.dim,):
            raise ValueError(f'obs_rms has dim {mean.shape[0]}, expected {self.dim}')
        self.mean, self.var, self.count = mean, var, float(np.asarray(state['count']))
        self.clip = clip_from_state(state)


def clip_from_state(state) -> Optional[float]:
    """Return the clip an ``obs_rms`` state records: inf -> None; absent (older files) -> 10."""
    if 'clip' not in state:
        return OBS_CLIP
    clip = float(np.asarray(state['clip']))
    return None if math.isinf(clip) else clip


def tanh(x: torch.Tensor, inplace: bool = False) -> torch.Tensor:
    """Return the hyperbolic tangent as ``2 sigmoid(2x) - 1`` (differentiable; a new tensor).

    ``inplace`` (outside autograd only, e.g. :func:`mlp_trace` on a layer's fresh output)
    doubles ``x`` in place instead of allocating a copy: the same numbers.

    On the CPU ``torch.tanh`` costs about as much as the 128x128 matrix product before it
    (2.2-2.5 ms on 5000 x 128 float32 values against 0.6 ms for ``torch.sigmoid``, one
    thread): a third of each value-fit evaluation. The doubling and halving are exact, so
    the result is within 1.8e-7 of tanh in float32 (3.3e-16 in float64; torch.tanh 3e-8),
    with the same range [-1, 1]. Every network here uses it, in the module forward pass and
    in :func:`mlp_trace`, so both give the same numbers.
    """
    if inplace:
        return torch.sigmoid(x.mul_(2.0)).mul_(2.0).sub_(1.0)
    # Out of place: sigmoid keeps its output for the backward pass.
    return torch.sigmoid(x * 2.0).mul(2.0).sub_(1.0)


class Tanh(nn.Module):
    """The tanh activation of :func:`tanh` as a layer (no parameters: ``nn.Tanh``'s place)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return tanh(x)


def mlp(in_dim: int, out_dim: int, hidden: Sequence[int] = (128, 128),
        activation: str = 'tanh') -> nn.Sequential:
    """Linear/act/.../Linear; layer indices 0, 2, 4 for two hidden layers."""
    acts = {'tanh': Tanh, 'relu': nn.ReLU}
    if activation not in acts:
        raise ValueError(f'network.activation must be one of {sorted(acts)}, got {activation!r}')
    layers = []
    last = in_dim
    for width in hidden:
        layers += [nn.Linear(last, int(width)), acts[activation]()]
        last = int(width)
    layers.append(nn.Linear(last, out_dim))
    return nn.Sequential(*layers)


class MlpTrace(NamedTuple):
    """What one forward pass of an :func:`mlp` keeps for its derivatives.

    ``inputs[l]`` is the input of the l-th Linear layer: ``inputs[0]`` the network input,
    ``inputs[l]`` (l >= 1) the activation ``h_l = act(z_l)`` of the layer before;
    ``activations[l]`` the name of that activation (``tanh`` or ``relu``); ``output`` the
    network output.
    """

    inputs: List[torch.Tensor]
    activations: List[str]
    output: torch.Tensor


_ACTIVATIONS = {Tanh: 'tanh', nn.ReLU: 'relu'}


def mlp_linears(net: nn.Sequential) -> List[nn.Linear]:
    """Return the Linear layers of an :func:`mlp` in order (``net.parameters()`` order)."""
    return [m for m in net if isinstance(m, nn.Linear)]


def mlp_trace(net: nn.Sequential, x: torch.Tensor) -> MlpTrace:
    """Forward pass of an :func:`mlp` (no autograd graph), keeping what the derivatives need."""
    inputs, names = [], []
    h = x
    with torch.no_grad():
        for module in net:
            if isinstance(module, nn.Linear):
                inputs.append(h)
                h = torch.addmm(module.bias, h, module.weight.t())
            elif type(module) in _ACTIVATIONS:
                names.append(_ACTIVATIONS[type(module)])
                h = tanh(h, inplace=True) if names[-1] == 'tanh' else torch.relu(h)
            else:
                raise TypeError(f'mlp_trace: unsupported layer {module!r}')
    return MlpTrace(inputs, names, h)


def _through_activation(name: str, grad: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
    """``act'(z) * grad`` given the activation's output ``h = act(z)`` (one fused kernel)."""
    if name == 'tanh':
        return torch.ops.aten.tanh_backward(grad, h)   # grad * (1 - h^2)
    return torch.ops.aten.threshold_backward(grad, h, 0)  # grad * 1[h > 0]


def mlp_jvp(net: nn.Sequential, trace: MlpTrace,
            tangents: Sequence[Tuple[torch.Tensor, torch.Tensor]]) -> torch.Tensor:
    """``J v``: the change of the output along parameter tangents ``(dW_l, db_l)`` per Linear.

    Forward-mode chain rule at the traced point: ``dz_l = h_{l-1} dW_l^T + db_l +
    dh_{l-1} W_l^T``, ``dh_l = act'(z_l) * dz_l``, with ``dh_0 = 0`` (the input is data).
    """
    dh = None
    with torch.no_grad():
        for i, (layer, (dw, db)) in enumerate(zip(mlp_linears(net), tangents)):
            dz = torch.addmm(db, trace.inputs[i], dw.t())
            if dh is not None:
                dz.addmm_(dh, layer.weight.t())
            if i < len(trace.activations):
                dh = _through_activation(trace.activations[i], dz, trace.inputs[i + 1])
    return dz


def mlp_vjp(net: nn.Sequential, trace: MlpTrace, grad_output: torch.Tensor
            ) -> List[Tuple[torch.Tensor, torch.Tensor]]:
    """``J^T u``: the gradient ``(dL/dW_l, dL/db_l)`` per Linear of ``L = sum(u * output)``.

    Back-propagation at the traced point: ``delta_L = u``, ``dL/dW_l = delta_l^T h_{l-1}``,
    ``dL/db_l = sum_i delta_l``, ``delta_{l-1} = act'(z_{l-1}) * (delta_l W_l)``.
    """
    linears = mlp_linears(net)
    grads: List[Tuple[torch.Tensor, torch.Tensor]] = []
    delta = grad_output
    with torch.no_grad():
        for i in range(len(linears) - 1, -1, -1):
            grads.append((delta.t() @ trace.inputs[i], delta.sum(0)))
            if i > 0:
                delta = _through_activation(trace.activations[i - 1],
                                            delta @ linears[i].weight, trace.inputs[i])
    return grads[::-1]


class Policy(nn.Module):
    """Stochastic policy pi_theta(a|s): categorical (discrete) or diagonal Gaussian (box).

    Input observations are already normalised. ``action_dim`` is ``n`` for discrete policies.
    """

    def __init__(self, obs_dim: int, action_dim: int, discrete: bool,
                 hidden: Sequence[int] = (128, 128), activation: str = 'tanh',
                 log_std_init: float = 0.0) -> None:
        super().__init__()
        self.obs_dim = int(obs_dim)
        self.action_dim = int(action_dim)
        self.discrete = bool(discrete)
        self.hidden = [int(h) for h in hidden]
        self.activation = activation
        self.net = mlp(obs_dim, action_dim, hidden, activation)
        # Small last layer: the initial policy is close to uniform / zero-mean (as in the
        # PyTorch TRPO code base LOGO was built on).
        with torch.no_grad():
            self.net[-1].weight.mul_(0.1)
            self.net[-1].bias.zero_()
        if not self.discrete:
            self.log_std = nn.Parameter(torch.full((action_dim,), float(log_std_init)))

    def distribution(self, obs: torch.Tensor) -> torch.distributions.Distribution:
        out = self.net(obs)
        if self.discrete:
            return torch.distributions.Categorical(logits=out)
        return torch.distributions.Normal(out, self.log_std.exp().expand_as(out))

    def log_prob(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Return log pi(a|s), one value per sample (summed over action dims for the Gaussian).

        The values of ``distribution(obs).log_prob``, by the same formulas (so the same
        floating-point numbers) without building the distribution object, which costs several
        forward passes of a small batch: ``(out - logsumexp(out))[a]``, or
        ``sum_j -(a_j - mean_j)^2 / (2 std_j^2) - log std_j - log sqrt(2 pi)``.
        """
        return self._log_prob_of(self.net(obs), actions)

    def _log_prob_of(self, out: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Return log pi(a|s) from the network's output ``out`` (see :meth:`log_prob`)."""
        if self.discrete:
            index = actions.long().reshape(out.shape[:-1]).unsqueeze(-1)
            logp = out - out.logsumexp(dim=-1, keepdim=True)
            return logp.gather(-1, index).squeeze(-1)
        std = self.log_std.exp()
        return (-((actions - out) ** 2) / (2 * std ** 2) - std.log() - LOG_SQRT_2PI).sum(-1)

    def mean_action(self, obs: torch.Tensor) -> torch.Tensor:
        out = self.net(obs)
        return out.argmax(-1) if self.discrete else out

    def sample(self, obs: torch.Tensor, deterministic: bool = False,
               generator: Optional[torch.Generator] = None) -> torch.Tensor:
        if deterministic:
            return self.mean_action(obs)
        return self._sample_from(self.net(obs), generator)

    def _sample_from(self, out: torch.Tensor,
                     generator: Union[None, torch.Generator, Sequence[torch.Generator]]
                     ) -> torch.Tensor:
        if isinstance(generator, (list, tuple)):
            return self._sample_rows(out, generator)
        if self.discrete:
            probs = torch.softmax(out, -1).reshape(-1, out.shape[-1])
            draw = torch.multinomial(probs, 1, generator=generator)
            return draw.reshape(out.shape[:-1])
        noise = torch.randn(out.shape, generator=generator, dtype=out.dtype)
        return out + self.log_std.exp() * noise

    def _sample_rows(self, out: torch.Tensor, generators: Sequence[torch.Generator]
                     ) -> torch.Tensor:
        """Draw row ``i`` of ``out`` (one env) from ``generators[i]`` alone."""
        if len(generators) != out.shape[0]:
            raise ValueError(f'one generator per row: got {len(generators)} for '
                             f'{out.shape[0]} rows')
        if self.discrete:
            probs = torch.softmax(out, -1)
            return torch.cat([torch.multinomial(probs[i:i + 1], 1, generator=g)
                              for i, g in enumerate(generators)]).reshape(out.shape[:-1])
        noise = torch.cat([torch.randn((1,) + out.shape[1:], generator=g, dtype=out.dtype)
                           for g in generators])
        return out + self.log_std.exp() * noise


def kl_divergence(old: torch.distributions.Distribution,
                  new: torch.distributions.Distribution) -> torch.Tensor:
    """Per-sample KL(old || new), summed over the action dims of a Gaussian."""
    kl = torch.distributions.kl_divergence(old, new)
    return kl if kl.dim() == 1 else kl.sum(-1)


def detach_distribution(dist: torch.distributions.Distribution
                        ) -> torch.distributions.Distribution:
    if isinstance(dist, torch.distributions.Categorical):
        return torch.distributions.Categorical(logits=dist.logits.detach())
    return torch.distributions.Normal(dist.loc.detach(), dist.scale.detach())


class ValueNet(nn.Module):
    """State-value function V(s) on normalised observations (same 128x128 tanh body)."""

    def __init__(self, obs_dim: int, hidden: Sequence[int] = (128, 128),
                 activation: str = 'tanh') -> None:
        super().__init__()
        self.net = mlp(obs_dim, 1, hidden, activation)
        with torch.no_grad():
            self.net[-1].weight.mul_(0.1)
            self.net[-1].bias.zero_()

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs).squeeze(-1)
