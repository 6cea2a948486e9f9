"""Export a trained policy for other runtimes: ONNX, or the torch-free ``.npz``.

    logo export RUN_OR_CHECKPOINT --format onnx|npz [--out FILE]

ONNX graph (opset :data:`OPSET`), one input and one output, both float32 with a dynamic batch
axis::

    obs    (batch, obs_dim)   the raw observation, as the env or the robot's topics give it
                              (the full observation of a censored policy)
    action (batch, out_dim)   logits over the n discrete actions, or the Gaussian mean (Box)

Inside the graph: the input projection of a censored policy (``meta['input_projection']``),
the normaliser ``(obs - mean) / sqrt(var + 1e-8)`` (clipped to the policy's ``obs_clip``
where its run set one), then the MLP. The
deterministic action is ``argmax(action)`` (an index into the action table) or ``action``
itself. The checkpoint's ``meta`` (task, action table, observation names, network) rides in
the model's metadata as ``logo_agent.meta`` (JSON), and the Box policy's ``log_std`` as
``logo_agent.log_std`` (JSON list), so a runtime needs nothing but the ``.onnx`` file.

RUN_OR_CHECKPOINT is a run directory, a ``.pt`` checkpoint or an exported ``.npz`` (a censored
behavior policy exists only as ``.npz``). torch's exporter (``dynamo=True``, with onnxscript)
writes the graph and the ``onnx`` package checks it: both from requirements-extras.txt.
"""
import contextlib
import io
import json
import os
from typing import Any, Dict, Optional

from logo_agent.core.fileio import atomic_open
from logo_agent.core.inference import InferenceError, NumpyPolicy
from logo_agent.core.policies import mlp, mlp_linears
import numpy as np
import torch
from torch import nn

OPSET = 18
FORMATS = ('onnx', 'npz')


class ExportError(Exception):
    """The export cannot be made (one-line message)."""


class RawObservationPolicy(nn.Module):
    """The policy network with its projection and normaliser in front: raw obs -> output.

    Built from a :class:`~logo_agent.core.inference.NumpyPolicy` (any ``.pt``, run
    directory or ``.npz``, censored ones included), in float32.
    """

    def __init__(self, policy: NumpyPolicy) -> None:
        super().__init__()
        widths = [w.shape[0] for w, _ in policy.layers]
        self.net = mlp(policy.layers[0][0].shape[1], widths[-1], widths[:-1],
                       policy.activation)
        with torch.no_grad():
            for linear, (weight, bias) in zip(mlp_linears(self.net), policy.layers):
                linear.weight.copy_(torch.as_tensor(weight))
                linear.bias.copy_(torch.as_tensor(bias))
        self.register_buffer('obs_mean', torch.as_tensor(policy.obs_mean))
        self.register_buffer('obs_scale', torch.as_tensor(policy.obs_scale))
        self.projected = policy.projection is not None
        index = policy.projection if self.projected else np.arange(policy.obs_dim)
        self.register_buffer('index', torch.as_tensor(index, dtype=torch.long))
        self.obs_clip = policy.obs_clip
        self.float().eval()

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = torch.index_select(obs, 1, self.index) if self.projected else obs
        x = (x - self.obs_mean) * self.obs_scale
        if self.obs_clip is not None:
            x = torch.clamp(x, -self.obs_clip, self.obs_clip)
        return self.net(x)


def _numpy_policy(target: str) -> NumpyPolicy:
    try:
        return NumpyPolicy.load(target)
    except InferenceError as err:
        raise ExportError(str(err)) from None


def export_onnx(target: str, out_path: str) -> Dict[str, Any]:
    """Write the ONNX graph of ``target`` (checkpoint, run directory or .npz); return a summary."""
    try:
        # optional extras (requirements-extras.txt): onnx checks the model, onnxscript is
        # what torch's exporter writes it with
        import onnx
        import onnxscript  # noqa: F401
    except ImportError:
        raise ExportError('--format onnx needs the onnx and onnxscript packages: pip install '
                          '-r requirements-extras.txt (or use --format npz)') from None
    policy = _numpy_policy(target)
    module = RawObservationPolicy(policy)
    example = torch.zeros(2, policy.obs_dim, dtype=torch.float32)
    with torch.no_grad(), contextlib.redirect_stdout(io.StringIO()):
        # the exporter reports its passes on stdout, where `logo export` prints its JSON
        program = torch.onnx.export(
            module, (example,), dynamo=True, opset_version=OPSET, verbose=False,
            input_names=['obs'], output_names=['action'],
            dynamic_shapes=({0: torch.export.Dim('batch')},))
    model = program.model_proto
    properties = {'logo_agent.meta': json.dumps(policy.meta, default=float)}
    if policy.log_std is not None:
        properties['logo_agent.log_std'] = json.dumps(np.asarray(policy.log_std).tolist())
    onnx.helper.set_model_props(model, properties)
    model.producer_name = 'logo_agent'
    onnx.checker.check_model(model)
    with atomic_open(out_path) as stream:
        stream.write(model.SerializeToString())
    return {'format': 'onnx', 'out': os.path.abspath(out_path), 'opset': OPSET,
            'input': ['obs', ['batch', policy.obs_dim]],
            'output': ['action', ['batch', policy.num_actions]],
            'action_type': 'discrete' if policy.discrete else 'box', 'task': policy.task}


def export_npz_policy(target: str, out_path: str) -> Dict[str, Any]:
    """Write the torch-free ``.npz`` (see :mod:`logo_agent.core.inference`); return a summary."""
    policy = _numpy_policy(target)
    policy.save_npz(out_path)
    return {'format': 'npz', 'out': os.path.abspath(out_path), 'obs_dim': policy.obs_dim,
            'action_type': 'discrete' if policy.discrete else 'box', 'task': policy.task}


def export(target: str, fmt: str, out_path: Optional[str] = None) -> Dict[str, Any]:
    """Export ``target`` (a checkpoint or a run directory) as ``fmt``; return a summary."""
    if fmt not in FORMATS:
        raise ExportError(f'--format {fmt!r} is not one of {", ".join(FORMATS)}')
    if out_path is None:
        stem = target.rstrip(os.sep)
        if os.path.isdir(stem):
            stem = os.path.join(stem, 'policy')
        else:
            stem = os.path.splitext(stem)[0]
        out_path = f'{stem}.{fmt}'
    if fmt == 'onnx':
        return export_onnx(target, out_path)
    return export_npz_policy(target, out_path)
