"""Torch-free policy inference: the checkpoint's MLP as a numpy forward pass.

A robot's single-board computer should not need torch to drive with a trained policy. This
module evaluates the network documented in :mod:`logo_agent.core.policies`::

    x = (obs - mean) / sqrt(var + 1e-8)     (clipped to +-obs_clip where the run set one)
    out = W_L (act(... act(W_1 x + b_1) ...)) + b_L      (act = tanh or relu)

and picks ``argmax(out)`` (discrete: an index into the action table) or ``out`` (box: the
Gaussian mean). Weights come either from a loaded checkpoint dict (any array-like values, so a
torch state_dict works without this module importing torch) or from an exported ``.npz``:

``.npz`` keys: ``net.<i>.weight`` / ``net.<i>.bias`` (float64, the Linear layers in order),
``obs_mean``, ``obs_var`` (obs_dim,), ``obs_clip`` (0-d; inf: no clip; absent: 10, what every
file written before the clip was recorded used), ``log_std`` (box only) and ``meta_json`` (a
0-d unicode array holding the checkpoint's ``meta`` as JSON). Loaded with ``allow_pickle=False``.

A censored policy (the paper's o(s): e.g. the 3-dim behavior policy driving the 9-dim
obstacle task) carries ``meta['input_projection']``, the observation indices its network
reads; ``meta['observation']['dim']`` is then the full observation it accepts.
"""
import json
import math
import os
import re
from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

from logo_agent.core.fileio import atomic_open
import numpy as np

OBS_CLIP = 10.0
OBS_EPS = 1e-8
_LAYER = re.compile(r'^net\.(\d+)\.(weight|bias)$')
_ACTIVATIONS = {'tanh': np.tanh, 'relu': lambda v: np.maximum(v, 0.0)}
#: The task geometry of robot policies that record none: the start facing +y, every waypoint
#: within 45 degrees ahead (what the tasks used before checkpoints recorded ``task_frame``).
LEGACY_TASK_FRAME: Dict[str, Any] = {'start_pose': [0.0, 0.0, 1.5707963267948966],
                                     'waypoint_x_range': [-1.0, 1.0], 'waypoint_y': 1.0}


def _same_frame(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    """Whether two task geometries (``TaskConfig.frame``) agree, to 1e-6."""
    try:
        return all(np.allclose(np.asarray(a[k], dtype=float), np.asarray(b[k], dtype=float),
                               atol=1e-6, rtol=0.0)
                   for k in ('start_pose', 'waypoint_x_range', 'waypoint_y'))
    except (KeyError, TypeError, ValueError):
        return False


PathLike = Union[str, os.PathLike]


class InferenceError(Exception):
    """Weights cannot be read or do not fit the request (one-line message)."""


def _as_array(value: Any) -> np.ndarray:
    if hasattr(value, 'detach'):  # a torch tensor, without importing torch
        value = value.detach().cpu().numpy()
    return np.asarray(value, dtype=np.float64)


class NumpyPolicy:
    """A deterministic policy evaluated with numpy only."""

    def __init__(self, layers: List[Tuple[np.ndarray, np.ndarray]], activation: str,
                 obs_mean: np.ndarray, obs_var: np.ndarray, meta: Mapping[str, Any],
                 log_std: Optional[np.ndarray] = None,
                 obs_clip: Optional[float] = None) -> None:
        if activation not in _ACTIVATIONS:
            raise InferenceError(f'network.activation {activation!r} is not one of '
                                 f'{sorted(_ACTIVATIONS)}')
        if not layers:
            raise InferenceError('no net.<i>.weight layers in the weights')
        for key in ('observation', 'action', 'network'):
            if key in meta and not isinstance(meta[key], Mapping):
                raise InferenceError(f'meta.{key} must be a mapping, got '
                                     f'{type(meta[key]).__name__}; the checkpoint is corrupt')
        self.layers = [(np.ascontiguousarray(w), np.ascontiguousarray(b)) for w, b in layers]
        self.activation = activation
        self._act = _ACTIVATIONS[activation]
        self.obs_mean = np.asarray(obs_mean, dtype=np.float64).reshape(-1)
        self.obs_var = np.asarray(obs_var, dtype=np.float64).reshape(-1)
        self.obs_scale = 1.0 / np.sqrt(self.obs_var + OBS_EPS)
        #: |normalised input| bound, or None: the inputs reach the network unclipped.
        self.obs_clip = None if obs_clip is None or math.isinf(obs_clip) else float(obs_clip)
        self.meta: Dict[str, Any] = dict(meta)
        self.log_std = log_std
        dim = self.layers[0][0].shape[1]
        projection = self.meta.get('input_projection')
        self.projection = None if projection is None else np.asarray(projection, dtype=int)
        if self.projection is not None and (self.projection.shape != (dim,) or np.any(
                self.projection < 0) or np.any(self.projection >= self.obs_dim)):
            raise InferenceError(f'meta.input_projection {projection} does not fit a network '
                                 f'of input dim {dim} and observation dim {self.obs_dim}')
        if self.obs_mean.shape != (dim,) or self.obs_scale.shape != (dim,):
            raise InferenceError(f'obs_rms has dim {self.obs_mean.shape[0]}, the network '
                                 f'takes {dim}')
        for (w, b), (w_next, _) in zip(self.layers, self.layers[1:]):
            if b.shape != (w.shape[0],) or w_next.shape[1] != w.shape[0]:
                raise InferenceError('layer shapes do not chain; the weights are corrupt')

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_checkpoint_dict(cls, obj: Mapping[str, Any]) -> 'NumpyPolicy':
        """Build from a checkpoint dict (as returned by checkpoint.load_checkpoint)."""
        try:
            return cls._from_checkpoint_dict(obj)
        except (AttributeError, IndexError, KeyError, TypeError, ValueError) as err:
            text = ' '.join(str(err).split()) or type(err).__name__
            raise InferenceError(f'malformed checkpoint contents ({type(err).__name__}: '
                                 f'{text[:160]})') from None

    @classmethod
    def _from_checkpoint_dict(cls, obj: Mapping[str, Any]) -> 'NumpyPolicy':
        try:
            state = obj['policy']
            meta = obj['meta']
            rms = obj['obs_rms']
        except (KeyError, TypeError):
            raise InferenceError('not a logo_agent checkpoint (needs policy, meta, obs_rms)')
        found: Dict[int, Dict[str, np.ndarray]] = {}
        for key, value in state.items():
            match = _LAYER.match(key)
            if match:
                found.setdefault(int(match.group(1)), {})[match.group(2)] = _as_array(value)
        try:
            layers = [(found[i]['weight'], found[i]['bias']) for i in sorted(found)]
        except KeyError:
            raise InferenceError('a net.<i> layer lacks its weight or bias')
        log_std = _as_array(state['log_std']) if 'log_std' in state else None
        activation = meta.get('network', {}).get('activation', 'tanh')
        clip = float(_as_array(rms['clip'])) if 'clip' in rms else OBS_CLIP
        return cls(layers, activation, _as_array(rms['mean']), _as_array(rms['var']), meta,
                   log_std, clip)

    @classmethod
    def from_npz(cls, path: PathLike) -> 'NumpyPolicy':
        """Load an exported ``.npz`` (see the module docstring)."""
        try:
            with np.load(os.fspath(path), allow_pickle=False) as data:
                arrays = {key: data[key] for key in data.files}
        except Exception as err:  # noqa: B902 - BadZipFile, EOFError, zlib.error, ...: corrupt
            first = ' '.join(str(err).split()) or type(err).__name__
            raise InferenceError(f'{path}: not a readable .npz policy ({first})') from None
        if 'meta_json' not in arrays or 'obs_mean' not in arrays:
            raise InferenceError(f'{path}: not an exported policy (needs meta_json, obs_mean)')
        try:
            meta = json.loads(str(arrays['meta_json']))
        except ValueError as err:
            raise InferenceError(f'{path}: meta_json is not valid JSON ({err})') from None
        if not isinstance(meta, dict):
            raise InferenceError(f'{path}: meta_json must hold a JSON object, got '
                                 f'{type(meta).__name__}')
        rms = {'mean': arrays['obs_mean'], 'var': arrays['obs_var']}
        if 'obs_clip' in arrays:
            rms['clip'] = arrays['obs_clip']
        obj = {'meta': meta, 'obs_rms': rms,
               'policy': {k: v for k, v in arrays.items() if _LAYER.match(k) or k == 'log_std'}}
        return cls.from_checkpoint_dict(obj)

    def with_meta(self, **updates: Any) -> 'NumpyPolicy':
        """Return a copy whose meta is updated (e.g. task, action table, input_projection)."""
        meta = dict(self.meta, **updates)
        return NumpyPolicy(self.layers, self.activation, self.obs_mean, self.obs_var, meta,
                           self.log_std, self.obs_clip)

    @classmethod
    def load(cls, path: PathLike, expect_obs_dim: Optional[int] = None,
             expect_task: Optional[str] = None,
             expect_actions: Optional[int] = None,
             expect_frame: Optional[Mapping[str, Any]] = None) -> 'NumpyPolicy':
        """Load a ``.npz`` (no torch) or a ``.pt`` checkpoint / run dir (needs torch).

        Refuses weights for another observation size, task, number of actions or task
        geometry (``expect_frame``: a ``TaskConfig.frame``) with a message naming both sides.
        """
        path = os.fspath(path)
        if path.endswith('.npz'):
            if not os.path.isfile(path):
                raise InferenceError(f'{path}: no such policy file')
            policy = cls.from_npz(path)
        else:
            # lazy: .pt checkpoints need torch; the policy node runs on .npz without it
            from logo_agent.core.checkpoint import CheckpointError, load_checkpoint
            try:
                policy = cls.from_checkpoint_dict(load_checkpoint(path))
            except CheckpointError as err:
                raise InferenceError(str(err)) from None
        policy.check(path, expect_obs_dim, expect_task, expect_actions, expect_frame)
        return policy

    def check(self, where: str, expect_obs_dim: Optional[int] = None,
              expect_task: Optional[str] = None, expect_actions: Optional[int] = None,
              expect_frame: Optional[Mapping[str, Any]] = None) -> None:
        """Raise InferenceError when the policy does not fit the expectation."""
        if expect_obs_dim is not None and self.obs_dim != int(expect_obs_dim):
            raise InferenceError(
                f'{where}: policy observation dim {self.obs_dim} does not match the task '
                f'observation dim {int(expect_obs_dim)}; use a policy trained for this task')
        if expect_task is not None and self.task != expect_task:
            raise InferenceError(f'{where}: policy task {self.task!r} does not match the '
                                 f'expected {expect_task!r}; use a policy trained for it')
        if expect_actions is not None and self.num_actions != int(expect_actions):
            raise InferenceError(f'{where}: policy has {self.num_actions} actions, the task '
                                 f'{int(expect_actions)}')
        if expect_frame is not None and self.task is not None:
            trained = self.task_frame
            if not _same_frame(trained, expect_frame):
                raise InferenceError(
                    f"{where}: policy was trained with task.start_pose {trained['start_pose']} "
                    f"(waypoints x in {trained['waypoint_x_range']} at y = "
                    f"{trained['waypoint_y']}), the task config has "
                    f"{list(expect_frame['start_pose'])} ({list(expect_frame['waypoint_x_range'])}"
                    f" at y = {expect_frame['waypoint_y']}): use a policy trained for this "
                    'geometry, or a task config that matches the policy')

    # -- properties ---------------------------------------------------------------------
    @property
    def obs_dim(self) -> int:
        """Dimension of the observation the policy accepts (before any projection)."""
        if self.meta.get('input_projection') is not None:
            return int(self.meta['observation']['dim'])
        return int(self.layers[0][0].shape[1])

    @property
    def discrete(self) -> bool:
        return self.meta.get('action', {}).get('type', 'discrete') == 'discrete'

    @property
    def num_actions(self) -> int:
        return int(self.layers[-1][0].shape[0])

    @property
    def task_frame(self) -> Dict[str, Any]:
        """The task geometry the policy was trained in (``TaskConfig.frame``).

        Policies that record none were trained before the geometry was recorded, all with
        the start facing +y: :data:`LEGACY_TASK_FRAME`.
        """
        return dict(self.meta.get('task_frame') or LEGACY_TASK_FRAME)

    @property
    def task(self) -> Optional[str]:
        return self.meta.get('task')

    @property
    def action_table(self) -> Optional[np.ndarray]:
        table = self.meta.get('action', {}).get('table')
        return None if table is None else np.asarray(table, dtype=np.float64)

    # -- evaluation ---------------------------------------------------------------------
    def forward(self, obs: np.ndarray) -> np.ndarray:
        """Return logits (discrete) or the action mean (box), for one obs or a batch."""
        x = np.asarray(obs, dtype=np.float64)
        if self.projection is not None:
            x = x[..., self.projection]
        x = (x - self.obs_mean) * self.obs_scale
        if self.obs_clip is not None:
            x = np.clip(x, -self.obs_clip, self.obs_clip)
        last = len(self.layers) - 1
        for i, (w, b) in enumerate(self.layers):
            x = x @ w.T + b
            if i < last:
                x = self._act(x)
        return x

    def act(self, obs: np.ndarray) -> Union[int, np.ndarray]:
        """Return the deterministic action: argmax index (discrete) or the mean (box)."""
        out = self.forward(obs)
        if self.discrete:
            return int(np.argmax(out)) if out.ndim == 1 else np.argmax(out, axis=-1)
        return out

    def sample(self, obs: np.ndarray, rng: np.random.Generator) -> Union[int, np.ndarray]:
        """Draw an action from the policy's distribution (categorical or Gaussian)."""
        out = self.forward(obs)
        if self.discrete:
            z = out - np.max(out, axis=-1, keepdims=True)
            p = np.exp(z)
            p /= p.sum(axis=-1, keepdims=True)
            if out.ndim == 1:
                return int(rng.choice(len(p), p=p))
            return np.array([rng.choice(p.shape[-1], p=row) for row in p])
        if self.log_std is None:
            return out
        return out + np.exp(self.log_std) * rng.standard_normal(out.shape)

    def command(self, obs: np.ndarray, rng: Optional[np.random.Generator] = None
                ) -> np.ndarray:
        """Return the (v, omega) command: the action table row, or the box action itself.

        The action is the argmax (the mean), or drawn from the policy with ``rng``.
        """
        action = self.act(obs) if rng is None else self.sample(obs, rng)
        if self.discrete:
            table = self.action_table
            if table is None:
                raise InferenceError('the policy has no action table: it cannot drive a robot')
            return table[action]
        return np.asarray(action, dtype=np.float64)

    # -- export -------------------------------------------------------------------------
    def save_npz(self, path: PathLike) -> None:
        """Write the weights as a torch-free ``.npz`` atomically."""
        arrays = {f'net.{2 * i}.weight': w for i, (w, _) in enumerate(self.layers)}
        arrays.update({f'net.{2 * i}.bias': b for i, (_, b) in enumerate(self.layers)})
        arrays['obs_mean'] = self.obs_mean
        arrays['obs_var'] = self.obs_var
        arrays['obs_clip'] = np.array(math.inf if self.obs_clip is None else self.obs_clip)
        if self.log_std is not None:
            arrays['log_std'] = self.log_std
        arrays['meta_json'] = np.array(json.dumps(self.meta, default=float))
        with atomic_open(path) as stream:
            np.savez(stream, **arrays)


def export_npz(checkpoint: PathLike, out_path: PathLike) -> NumpyPolicy:
    """Export a ``.pt`` checkpoint (or run dir) to a torch-free ``.npz``; needs torch."""
    policy = NumpyPolicy.load(checkpoint)
    policy.save_npz(out_path)
    return policy
