"""A Stable-Baselines3 model (``model.zip``) as the behavior policy pi_b, without unpickling.

``guidance.checkpoint: path/to/model.zip`` (PPO, A2C, or sb3-contrib's TRPO: the
``ActorCriticPolicy`` behind ``MlpPolicy``; Discrete or Box actions). LOGO's guidance needs
only log pi_b(a|o(s)), which the SB3 policy's distribution gives.

How it is loaded, and why not ``PPO.load``: an SB3 zip holds ``data`` (JSON in which the
spaces, the policy class, the schedules and a ``policy_kwargs`` with classes in it are
cloudpickled) and ``policy.pth`` (the state dict). ``PPO.load`` unpickles those JSON entries,
and unpickling a user's file runs whatever code it names. Here:

* the weights come from SB3's own zip reader, ``load_from_zip_file(path, load_data=False)``,
  which reads ``policy.pth`` with ``torch.load(weights_only=True)``;
* the JSON is read as JSON: the policy class must be ``ActorCriticPolicy`` (its name in the
  readable part of the entry); the observation and action spaces are the env's (their shape
  and size are checked against the readable part of the saved ones); ``policy_kwargs`` is
  taken when it is plain JSON, or rebuilt from its readable entries (``net_arch``,
  ``activation_fn`` by its torch.nn class name, a few numbers and flags); anything else in
  it is refused with a message;
* the policy is built by SB3 (``ActorCriticPolicy(observation_space, action_space, ...)``)
  and ``load_state_dict`` of those weights must fit it exactly.

An SB3 policy sees the raw observation (a ``VecNormalize`` wrapper's statistics are a separate
pickle, not read: train pi_b without it, or normalise inside the env).
"""
import json
import os
import re
from typing import Any, Dict, Mapping, Tuple
import zipfile

import gymnasium
import numpy as np
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.save_util import load_from_zip_file
import torch
from torch import nn


class SB3PolicyError(ValueError):
    """An SB3 model cannot serve as pi_b here (one-line message)."""


#: Activations a rebuilt ``policy_kwargs.activation_fn`` may name (torch.nn classes).
ACTIVATIONS = {name: getattr(nn, name) for name in (
    'Tanh', 'ReLU', 'ELU', 'LeakyReLU', 'SiLU', 'GELU', 'Sigmoid', 'Softplus')}
#: Readable ``policy_kwargs`` entries taken as they are (numbers and flags).
PLAIN_KWARGS = ('net_arch', 'log_std_init', 'ortho_init', 'share_features_extractor',
                'squash_output', 'full_std', 'use_expln', 'normalize_images')
_CLASS_NAME = re.compile(r"^<class '([\w.]+)'>$")
_METHOD_OF = re.compile(r'^<function (\w+)\.__init__ at ')


class IdentityNormalizer:
    """The normaliser of a policy that reads the raw observation (SB3's): ``normalize`` is x."""

    def __init__(self, dim: int) -> None:
        self.dim = int(dim)

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(obs, dtype=np.float64)


class SB3Behavior(nn.Module):
    """pi_b(.|o) of an SB3 ``ActorCriticPolicy``, as :class:`BehaviorPolicyCost` asks it."""

    def __init__(self, policy: ActorCriticPolicy) -> None:
        super().__init__()
        self.policy = policy.eval()
        self.discrete = isinstance(policy.action_space, gymnasium.spaces.Discrete)

    def distribution(self, obs: torch.Tensor) -> torch.distributions.Distribution:
        """Return pi_b(.|obs) as a torch Categorical, or a Normal per action dimension."""
        return self.policy.get_distribution(obs).distribution


def _data(path: str) -> Dict[str, Any]:
    try:
        with zipfile.ZipFile(path) as archive:
            text = archive.read('data').decode('utf-8')
    except (OSError, KeyError, zipfile.BadZipFile) as err:
        raise SB3PolicyError(f'{path}: not a Stable-Baselines3 model zip ({err})') from None
    try:
        data = json.loads(text)
    except ValueError as err:
        raise SB3PolicyError(f'{path}: its data entry is not JSON ({err})') from None
    if not isinstance(data, dict) or 'policy_class' not in data:
        raise SB3PolicyError(f'{path}: not a Stable-Baselines3 model zip (no policy_class)')
    return data


def _policy_class_name(entry: Any) -> str:
    if isinstance(entry, Mapping):
        match = _METHOD_OF.match(str(entry.get('__init__', '')))
        if match:
            return match.group(1)
    return '?'


def _policy_kwargs(path: str, entry: Any) -> Dict[str, Any]:
    if entry is None:
        return {}
    if not isinstance(entry, Mapping):
        raise SB3PolicyError(f'{path}: policy_kwargs is not a mapping')
    if ':serialized:' not in entry:
        kwargs = dict(entry)
    else:
        kwargs = {k: v for k, v in entry.items() if not k.startswith(':')}
        activation = kwargs.get('activation_fn')
        if activation is not None:
            match = _CLASS_NAME.match(str(activation))
            name = match.group(1).rpartition('.')[2] if match else str(activation)
            if name not in ACTIVATIONS:
                raise SB3PolicyError(f'{path}: policy_kwargs.activation_fn {activation} is not '
                                     f'one of torch.nn {", ".join(ACTIVATIONS)}')
            kwargs['activation_fn'] = ACTIVATIONS[name]
    other = sorted(set(kwargs) - set(PLAIN_KWARGS) - {'activation_fn'})
    if other:
        raise SB3PolicyError(f'{path}: policy_kwargs {", ".join(other)} cannot be read '
                             'without unpickling; only net_arch, activation_fn and '
                             f'{", ".join(PLAIN_KWARGS[1:])} are')
    if kwargs.get('squash_output'):
        raise SB3PolicyError(f'{path}: policy_kwargs.squash_output (gSDE) is not supported')
    return kwargs


def _check_spaces(path: str, data: Mapping[str, Any], obs_dim: int, action_space: Any) -> None:
    obs = data.get('observation_space') or {}
    shape = obs.get('_shape') if isinstance(obs, Mapping) else None
    if 'Box' not in str(obs.get(':type:', '')) or shape is None or int(np.prod(shape)) != obs_dim:
        raise SB3PolicyError(f'{path}: the model observes {obs.get(":type:", "?")} of shape '
                             f'{shape}, pi_b here sees Box({obs_dim},); train it on this '
                             'observation (or set guidance.projection)')
    act = data.get('action_space') or {}
    kind = str(act.get(':type:', ''))
    if isinstance(action_space, gymnasium.spaces.Discrete):
        fits = 'Discrete' in kind and int(act.get('n', -1)) == int(action_space.n)
        want = f'Discrete({action_space.n})'
    else:
        fits = 'Box' in kind and list(act.get('_shape') or []) == list(action_space.shape)
        want = f'Box{tuple(action_space.shape)}'
    if not fits:
        have = f"{kind.rpartition('.')[2].rstrip(chr(39) + '>') or '?'} n={act.get('n')} " \
               f"shape={act.get('_shape')}"
        raise SB3PolicyError(f'{path}: the model acts in {have}, the env in {want}')
    if data.get('use_sde'):
        raise SB3PolicyError(f'{path}: a model trained with use_sde (gSDE) is not supported')


def load_sb3_behavior(path: str, obs_dim: int, action_space: Any
                      ) -> Tuple[SB3Behavior, IdentityNormalizer]:
    """Load ``path`` as pi_b for ``obs_dim`` observations and ``action_space`` (see above)."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise SB3PolicyError(f'{path}: no such SB3 model file')
    data = _data(path)
    name = _policy_class_name(data['policy_class'])
    if name != 'ActorCriticPolicy':
        raise SB3PolicyError(f'{path}: its policy class is {name}; pi_b must be an '
                             'ActorCriticPolicy (MlpPolicy of PPO, A2C or TRPO)')
    _check_spaces(path, data, obs_dim, action_space)
    kwargs = _policy_kwargs(path, data.get('policy_kwargs'))
    observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
    policy = ActorCriticPolicy(observation_space, action_space, lambda _: 0.0, **kwargs)
    try:
        _, params, _ = load_from_zip_file(path, load_data=False, device='cpu')
    except Exception as err:  # noqa: B902 - a corrupt zip or a pickled policy.pth
        first = ' '.join(str(err).split())[:160] or type(err).__name__
        raise SB3PolicyError(f'{path}: its policy.pth cannot be read as weights ({first})'
                             ) from None
    if 'policy' not in params:
        raise SB3PolicyError(f'{path}: the zip holds no policy.pth')
    try:
        policy.load_state_dict(params['policy'])
    except RuntimeError as err:
        raise SB3PolicyError(f'{path}: its weights do not fit the policy its policy_kwargs '
                             f'describe ({" ".join(str(err).split())[:160]})') from None
    return SB3Behavior(policy), IdentityNormalizer(obs_dim)
