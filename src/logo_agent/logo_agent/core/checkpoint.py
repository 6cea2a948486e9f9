"""Self-describing policy checkpoints.

A checkpoint is one file loadable with ``torch.load(path, weights_only=True)`` that holds only
plain containers (dict, list, str, int, float, bool, None) and tensors::

    {
      'format_version': 1,
      'meta': {
        'env_id': 'SparseHopper-v5',
        'task': None,                       # or a task name (robot tasks)
        'observation': {'dim': 11, 'names': None},
        'action': {'type': 'box', 'low': [...], 'high': [...]}
                  or {'type': 'discrete', 'n': 15, 'table': [[v, w], ...] or None},
        'network': {'hidden': [128, 128], 'activation': 'tanh'},
        'version': '0.1.0',                 # logo_agent version that wrote it
        ...                                 # algorithm, iteration, eval_return, ...
      },
      'policy': Policy.state_dict(),        # keys documented in logo_agent.core.policies
      'obs_rms': {'mean': (dim,), 'var': (dim,), 'count': (), 'clip': ()},  # clip inf: none
      'trainer': {...},                     # optional: value nets, discriminator, schedule, RNG
    }

The network computes ``(obs - mean) / sqrt(var + 1e-8)`` (clipped to +-clip where the run set
``algorithm.obs_clip``; a checkpoint without ``clip`` was trained with +-10) ->
Linear/Tanh/Linear/Tanh/Linear -> logits (discrete) or mean (box, std = exp(log_std)).
Files are written atomically (temporary file in the same directory, then ``os.replace``).
"""
import os
from typing import Any, Dict, Mapping, Optional, Tuple, Union

import gymnasium
from logo_agent.core.fileio import atomic_open
from logo_agent.core.policies import Policy, RunningMeanStd
import numpy as np
import torch


FORMAT_VERSION = 1
PACKAGE_VERSION = '0.1.0'

ActionSpec = Dict[str, Any]


class CheckpointError(Exception):
    """A checkpoint cannot be read or does not fit what the caller expects (one-line message)."""


def action_spec_from_space(space: Any, table: Optional[Any] = None) -> ActionSpec:
    """Describe a gymnasium ``Discrete`` or ``Box`` action space as a checkpoint ``action``."""
    if isinstance(space, gymnasium.spaces.Discrete):
        tab = None if table is None else np.asarray(table, dtype=np.float64).tolist()
        return {'type': 'discrete', 'n': int(space.n), 'table': tab}
    if isinstance(space, gymnasium.spaces.Box):
        return {'type': 'box', 'low': np.asarray(space.low, np.float64).reshape(-1).tolist(),
                'high': np.asarray(space.high, np.float64).reshape(-1).tolist()}
    raise CheckpointError(f'unsupported action space {space!r}: use Discrete or Box')


def make_meta(env_id: str, obs_dim: int, action: ActionSpec, hidden=(128, 128),
              activation: str = 'tanh', task: Optional[str] = None,
              obs_names: Optional[list] = None, **extra: Any) -> Dict[str, Any]:
    meta = {'env_id': str(env_id), 'task': task,
            'observation': {'dim': int(obs_dim),
                            'names': None if obs_names is None else list(obs_names)},
            'action': dict(action),
            'network': {'hidden': [int(h) for h in hidden], 'activation': activation},
            'version': PACKAGE_VERSION}
    meta.update(extra)
    return meta


def atomic_torch_save(obj: Any, path: Union[str, os.PathLike]) -> None:
    """``torch.save`` to ``path`` atomically."""
    with atomic_open(path) as stream:
        torch.save(obj, stream)


def save_checkpoint(path: Union[str, os.PathLike], policy: Policy, obs_rms: RunningMeanStd,
                    meta: Mapping[str, Any], trainer_state: Optional[Dict[str, Any]] = None
                    ) -> None:
    """Write a checkpoint atomically (see the module docstring for the format)."""
    obj = {'format_version': FORMAT_VERSION, 'meta': dict(meta),
           'policy': {k: v.detach().cpu().clone() for k, v in policy.state_dict().items()},
           'obs_rms': obs_rms.state_dict()}
    if trainer_state is not None:
        obj['trainer'] = trainer_state
    atomic_torch_save(obj, path)


def _describe_action(spec: Mapping[str, Any]) -> str:
    if spec.get('type') == 'discrete':
        return f"Discrete({spec.get('n')})"
    return f"Box(dim={len(spec.get('low', []))})"


def _check_action(path: str, have: Mapping[str, Any], want: Any) -> None:
    if not isinstance(want, Mapping):
        want = action_spec_from_space(want)
    mismatch = have.get('type') != want.get('type')
    if not mismatch and have['type'] == 'discrete':
        mismatch = int(have['n']) != int(want['n'])
    elif not mismatch:
        hl, wl = np.asarray(have['low'], float), np.asarray(want['low'], float)
        hh, wh = np.asarray(have['high'], float), np.asarray(want['high'], float)
        mismatch = hl.shape != wl.shape or not (np.allclose(hl, wl) and np.allclose(hh, wh))
    if mismatch:
        raise CheckpointError(
            f'{path}: checkpoint action space {_describe_action(have)} does not match the '
            f'expected {_describe_action(want)}; use a checkpoint trained for this task')


def load_checkpoint(path: Union[str, os.PathLike], expect_obs_dim: Optional[int] = None,
                    expect_action: Optional[Any] = None, expect_task: Optional[str] = None
                    ) -> Dict[str, Any]:
    """Load and validate a checkpoint; raise ``CheckpointError`` with a one-line message.

    ``expect_action`` is an action spec dict (as in ``meta['action']``) or a gymnasium space.
    A mismatch of observation dim, action space or task names both sides.
    """
    path = os.fspath(path)
    if os.path.isdir(path):
        path = resolve_checkpoint_path(path)
    if not os.path.isfile(path):
        raise CheckpointError(f'{path}: no such checkpoint file')
    try:
        obj = torch.load(path, map_location='cpu', weights_only=True)
    except Exception as exc:  # noqa: B902 - any unpickling failure is a bad file
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(f'{path}: not a readable logo_agent checkpoint ({first})')
    if not isinstance(obj, dict) or 'meta' not in obj or 'policy' not in obj:
        raise CheckpointError(f'{path}: not a logo_agent checkpoint (missing meta/policy)')
    if obj.get('format_version') != FORMAT_VERSION:
        raise CheckpointError(f"{path}: checkpoint format_version {obj.get('format_version')}"
                              f' is not supported (this code reads {FORMAT_VERSION})')
    meta = obj['meta']
    for key in ('env_id', 'observation', 'action', 'network'):
        if key not in meta:
            raise CheckpointError(f'{path}: checkpoint meta lacks {key!r}')
    try:
        obs_dim = int(meta['observation']['dim'])
        if not isinstance(meta['action'], Mapping) or not isinstance(meta['network'], Mapping):
            raise TypeError('meta.action and meta.network must be mappings')
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f'{path}: malformed checkpoint meta ({exc})') from None
    if expect_obs_dim is not None and int(expect_obs_dim) != obs_dim:
        raise CheckpointError(
            f'{path}: checkpoint observation dim {obs_dim} does not match the expected '
            f'{int(expect_obs_dim)}; use a checkpoint trained for this observation')
    if expect_action is not None:
        try:
            _check_action(path, meta['action'], expect_action)
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f'{path}: malformed checkpoint meta.action ({exc})') from None
    if expect_task is not None and meta.get('task') != expect_task:
        raise CheckpointError(f"{path}: checkpoint task {meta.get('task')!r} does not match "
                              f'the expected {expect_task!r}')
    return obj


def resolve_checkpoint_path(path: Union[str, os.PathLike], which: str = 'best') -> str:
    """Map a run directory to its ``checkpoints/<which>.pt`` (falls back to latest)."""
    path = os.fspath(path)
    if os.path.isfile(path):
        return path
    for name in (which, 'latest', 'best'):
        for cand in (os.path.join(path, 'checkpoints', f'{name}.pt'),
                     os.path.join(path, f'{name}.pt')):
            if os.path.isfile(cand):
                return cand
    raise CheckpointError(f'{path}: no checkpoints/best.pt or checkpoints/latest.pt inside')


def policy_from_checkpoint(obj: Mapping[str, Any]) -> Tuple[Policy, RunningMeanStd]:
    """Rebuild the policy network and its observation normaliser from a loaded checkpoint."""
    meta = obj['meta']
    act = meta['action']
    discrete = act['type'] == 'discrete'
    act_dim = int(act['n']) if discrete else len(act['low'])
    obs_dim = int(meta['observation']['dim'])
    net = meta['network']
    dtype = obj['policy']['net.0.weight'].dtype
    policy = Policy(obs_dim, act_dim, discrete, net['hidden'], net['activation']).to(dtype)
    try:
        policy.load_state_dict(obj['policy'])
    except RuntimeError as exc:
        raise CheckpointError(f'policy weights do not fit meta.network: {str(exc)[:200]}')
    rms = RunningMeanStd(obs_dim)
    rms.load_state_dict(obj['obs_rms'])
    return policy, rms
