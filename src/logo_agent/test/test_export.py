"""``logo export``: the ONNX graph run in onnxruntime gives the torch policy's numbers.

Tolerance: the exported graph computes in float32, as the torch policy does; on 1000 random
raw observations (some far outside the normaliser's range, with and without a clip) the
outputs agree within
``atol = rtol = 1e-5`` and the deterministic actions (argmax / mean) are the same. Unclipped,
the 20 inputs at 100 times the data's range reach the first layer at about 1e3, where
float32's relative rounding (1.2e-7) is about 1e-4: there ``atol = 1e-4``.
"""
import json

from logo_agent import cli
from logo_agent.core.checkpoint import make_meta, save_checkpoint
from logo_agent.core.inference import NumpyPolicy
from logo_agent.core.policies import Policy, RunningMeanStd
from logo_agent.tasks import load_task_config
import numpy as np
import onnx
import onnxruntime
import pytest
import torch

ATOL = RTOL = 1e-5


def _checkpoint(path, discrete, obs_dim=9, seed=0, clip=None):
    torch.manual_seed(seed)
    cfg = load_task_config('obstacle')
    policy = Policy(obs_dim, 15 if discrete else 2, discrete)
    with torch.no_grad():  # the default init has a tiny last layer: make outputs distinct
        for p in policy.parameters():
            p.add_(0.3 * torch.randn_like(p))
    rms = RunningMeanStd(obs_dim, clip=clip)
    rms.update(np.random.default_rng(seed).normal(2.0, 3.0, size=(500, obs_dim)))
    if discrete:
        action = {'type': 'discrete', 'n': 15, 'table': cfg.action_table.tolist()}
    else:
        action = {'type': 'box', 'low': [-0.22, -2.84], 'high': [0.22, 2.84]}
    meta = make_meta('logo_agent/BulletObstacle-v0', obs_dim, action, task='obstacle')
    save_checkpoint(path, policy, rms, meta)
    return policy, rms


def _run_onnx(path, obs):
    session = onnxruntime.InferenceSession(str(path), providers=['CPUExecutionProvider'])
    (inp,), (out,) = session.get_inputs(), session.get_outputs()
    assert (inp.name, out.name) == ('obs', 'action')
    return session.run(None, {'obs': obs.astype(np.float32)})[0]


def _observations(obs_dim):
    obs = np.random.default_rng(1).normal(2.0, 5.0, size=(1000, obs_dim))
    obs[:20] *= 100.0  # far outside the normaliser's range: a clip at +-10 matters
    return obs


@pytest.mark.parametrize('clip', [None, 10.0], ids=['raw', 'clipped'])
@pytest.mark.parametrize('discrete', [True, False], ids=['discrete', 'box'])
def test_the_onnx_graph_maps_raw_observations_to_the_torch_policys_output(tmp_path, discrete,
                                                                          clip):
    ckpt = tmp_path / 'best.pt'
    policy, rms = _checkpoint(ckpt, discrete, clip=clip)
    obs = _observations(9)
    with torch.no_grad():
        x = torch.as_tensor(rms.normalize(obs.astype(np.float32)), dtype=torch.float32)
        expected = policy.net(x).numpy()
        expected_action = policy.mean_action(x).numpy()
    assert cli.main(['export', str(ckpt), '--format', 'onnx', '--out',
                     str(tmp_path / 'p.onnx')]) == 0
    got = _run_onnx(tmp_path / 'p.onnx', obs)
    assert got.shape == expected.shape and got.dtype == np.float32
    np.testing.assert_allclose(got[20:], expected[20:], atol=ATOL, rtol=RTOL)
    np.testing.assert_allclose(got[:20], expected[:20], atol=ATOL if clip else 1e-4, rtol=RTOL)
    action = got.argmax(-1) if discrete else got
    if discrete:
        np.testing.assert_array_equal(action, expected_action)
    else:
        np.testing.assert_allclose(action, expected_action, atol=ATOL, rtol=RTOL)
    props = {p.key: p.value for p in onnx.load(str(tmp_path / 'p.onnx')).metadata_props}
    meta = json.loads(props['logo_agent.meta'])
    assert meta['task'] == 'obstacle' and meta['action']['type'] == (
        'discrete' if discrete else 'box')
    if discrete:
        assert len(meta['action']['table']) == 15
    else:
        np.testing.assert_allclose(json.loads(props['logo_agent.log_std']),
                                   policy.log_std.detach().numpy(), atol=1e-7)


def test_a_censored_npz_policy_exports_with_its_projection_inside_the_graph(tmp_path):
    # The behavior policy of the obstacle task reads 3 of its 9 values (ship.py --projection).
    _checkpoint(tmp_path / 'small.pt', True, obs_dim=3)
    small = NumpyPolicy.load(tmp_path / 'small.pt')
    small.with_meta(input_projection=[0, 1, 2],
                    observation={'dim': 9, 'names': None}).save_npz(tmp_path / 'censored.npz')
    obs = _observations(9)
    reference = NumpyPolicy.load(tmp_path / 'censored.npz').forward(obs.astype(np.float32))
    assert cli.main(['export', str(tmp_path / 'censored.npz'), '--format', 'onnx', '--out',
                     str(tmp_path / 'c.onnx')]) == 0
    np.testing.assert_allclose(_run_onnx(tmp_path / 'c.onnx', obs), reference,
                               atol=ATOL, rtol=RTOL)


def test_npz_export_of_a_run_directory_lands_beside_its_checkpoints(tmp_path):
    run = tmp_path / 'run'
    (run / 'checkpoints').mkdir(parents=True)
    policy, rms = _checkpoint(run / 'checkpoints' / 'best.pt', True)
    assert cli.main(['export', str(run), '--format', 'npz']) == 0
    exported = NumpyPolicy.load(run / 'policy.npz')
    obs = _observations(9)
    with torch.no_grad():
        expected = policy.net(torch.as_tensor(rms.normalize(obs), dtype=torch.float32))
    np.testing.assert_allclose(exported.forward(obs), expected.numpy(), atol=ATOL, rtol=RTOL)


def test_exporting_a_file_that_is_no_checkpoint_is_one_line_error(tmp_path, capsys):
    bad = tmp_path / 'notes.pt'
    bad.write_text('not a checkpoint')
    assert cli.main(['export', str(bad), '--format', 'onnx']) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('logo export: error:') and 'notes.pt' in err
    assert '\n' not in err and not (tmp_path / 'notes.onnx').exists()
