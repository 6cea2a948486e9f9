"""Checkpoints and the policy network, and hostile or foreign files.

Layout, normalisation and the documented format; files that would run code, are damaged or
belong to another space are refused with one line, without running their code.
"""
import copy
import os
import pickle
import zipfile

import gymnasium
from logo_agent.core.checkpoint import (
    action_spec_from_space, CheckpointError, load_checkpoint, make_meta, policy_from_checkpoint,
    save_checkpoint,
)
from logo_agent.core.demos import DemonstrationError, load_demonstrations
from logo_agent.core.inference import InferenceError, NumpyPolicy
from logo_agent.core.policies import Policy, RunningMeanStd
import numpy as np
import pytest
import torch


class _WritesMarker:
    """Unpickling this object calls ``open(marker, 'w')``: code execution on load."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, 'w'))


def _payload(marker):
    return {'format_version': 1, 'meta': {'env_id': 'X-v0'}, 'policy': _WritesMarker(marker)}


def _good_checkpoint(path, obs_dim=3, n=15):
    meta = make_meta('X-v0', obs_dim, {'type': 'discrete', 'n': n, 'table': None})
    save_checkpoint(path, Policy(obs_dim, n, True), RunningMeanStd(obs_dim), meta)


@pytest.mark.parametrize('container', ['torch_zip', 'raw_pickle'])
def test_code_executing_pickle_is_refused_and_never_runs(tmp_path, container):
    marker = tmp_path / 'pwned'
    path = tmp_path / 'evil.pt'
    if container == 'torch_zip':
        torch.save(_payload(str(marker)), path)  # real torch checkpoint layout
    else:
        path.write_bytes(pickle.dumps(_payload(str(marker))))
    # sanity: the payload is live -- a plain unpickle would run it (done on a copy's marker)
    probe = tmp_path / 'probe'
    pickle.loads(pickle.dumps(_WritesMarker(str(probe))))
    assert probe.exists()
    with pytest.raises(CheckpointError) as err:
        load_checkpoint(path)
    msg = str(err.value)
    assert '\n' not in msg and 'not a readable' in msg and str(path) in msg
    assert not marker.exists()
    with pytest.raises(InferenceError, match='not a readable'):
        NumpyPolicy.load(path)
    assert not marker.exists()


def test_evil_pickle_inside_run_dir_is_refused(tmp_path):
    marker = tmp_path / 'pwned'
    (tmp_path / 'run' / 'checkpoints').mkdir(parents=True)
    torch.save(_payload(str(marker)), tmp_path / 'run' / 'checkpoints' / 'best.pt')
    with pytest.raises(CheckpointError, match='not a readable'):
        load_checkpoint(tmp_path / 'run')
    assert not marker.exists()


def _npz_with_object_array(path, marker, base=None):
    arrays = dict(base or {})
    arrays['evil'] = np.array([_WritesMarker(str(marker))], dtype=object)
    np.savez(path, **arrays)


def test_npz_policy_with_object_array_is_refused(tmp_path):
    good = tmp_path / 'good.npz'
    _good_checkpoint(tmp_path / 'ck.pt')
    NumpyPolicy.load(tmp_path / 'ck.pt').save_npz(good)
    with np.load(good) as data:
        base = {k: data[k] for k in data.files}
    marker = tmp_path / 'pwned'
    for key in ('evil', 'obs_mean', 'meta_json'):
        evil = tmp_path / f'evil_{key}.npz'
        arrays = dict(base)
        arrays[key] = np.array([_WritesMarker(str(marker))], dtype=object)
        np.savez(evil, **arrays)
        with pytest.raises(InferenceError) as err:
            NumpyPolicy.load(evil)
        assert '\n' not in str(err.value) and str(evil) in str(err.value)
    assert not marker.exists()


def test_npz_demonstrations_with_object_array_is_refused(tmp_path):
    marker = tmp_path / 'pwned'
    path = tmp_path / 'demos.npz'
    np.savez(path, observations=np.array([_WritesMarker(str(marker))], dtype=object),
             actions=np.zeros(1, np.int64))
    with pytest.raises(DemonstrationError) as err:
        load_demonstrations(str(path))
    assert '\n' not in str(err.value) and str(path) in str(err.value)
    assert not marker.exists()


def test_npz_policy_with_garbled_meta_json_is_refused(tmp_path):
    _good_checkpoint(tmp_path / 'ck.pt')
    good = tmp_path / 'good.npz'
    NumpyPolicy.load(tmp_path / 'ck.pt').save_npz(good)
    with np.load(good) as data:
        base = {k: data[k] for k in data.files}
    for bad in ('{not json', '[1, 2]', '"a string"'):
        path = tmp_path / 'bad.npz'
        np.savez(path, **dict(base, meta_json=np.array(bad)))
        with pytest.raises(InferenceError) as err:
            NumpyPolicy.load(path)
        assert '\n' not in str(err.value)


def _damaged(blob: bytes, rng, i: int, flips) -> bytes:
    """Return copy ``i`` of ``blob``: odd i cut at random, even i with flips() bytes flipped."""
    if i % 2:
        return blob[:int(rng.integers(0, len(blob)))]
    arr = bytearray(blob)
    for pos in rng.integers(0, len(arr), size=flips()):
        arr[pos] ^= 0xFF
    return bytes(arr)


def test_truncated_and_bitflipped_checkpoints_are_clean_errors(tmp_path):
    path = tmp_path / 'ck.pt'
    _good_checkpoint(path)
    blob = path.read_bytes()
    rng = np.random.default_rng(0)
    for i in range(20):
        bad = tmp_path / f'bad{i}.pt'
        bad.write_bytes(_damaged(blob, rng, i, lambda: 8))
        try:
            NumpyPolicy.load(bad)
        except InferenceError as err:
            assert '\n' not in str(err)
        # a flip inside stored tensor bytes may still load; that is not a crash


def test_truncated_and_bitflipped_npz_policies_are_clean_errors(tmp_path):
    _good_checkpoint(tmp_path / 'ck.pt')
    good = tmp_path / 'good.npz'
    NumpyPolicy.load(tmp_path / 'ck.pt').save_npz(good)
    blob = good.read_bytes()
    rng = np.random.default_rng(1)
    for i in range(40):
        bad = tmp_path / f'bad{i}.npz'
        bad.write_bytes(_damaged(blob, rng, i, lambda: int(rng.integers(1, 16))))
        try:
            NumpyPolicy.load(bad)
        except InferenceError as err:
            assert '\n' not in str(err) and str(bad) in str(err)


STRUCTURAL = {
    'network is a string': lambda o: o['meta'].__setitem__('network', 'x'),
    'obs_rms lacks var': lambda o: o['obs_rms'].pop('var'),
    'obs_rms is a string': lambda o: o.__setitem__('obs_rms', 'x'),
    'policy is a list': lambda o: o.__setitem__('policy', [1]),
    'observation is a string': lambda o: o['meta'].__setitem__('observation', 'x'),
    'observation dim is a string': lambda o: o['meta']['observation'].__setitem__('dim', 'x'),
    'action is a string': lambda o: o['meta'].__setitem__('action', 'x'),
    'action lacks n': lambda o: o['meta']['action'].pop('n'),
    'input_projection of strings': lambda o: o['meta'].__setitem__('input_projection', ['a']),
    'weights of the wrong shape': lambda o: o['policy'].__setitem__(
        'net.0.weight', torch.zeros(5, 7)),
}


@pytest.mark.parametrize('what', sorted(STRUCTURAL))
def test_structurally_wrong_checkpoints_are_clean_errors(tmp_path, what):
    """A weights_only-loadable file with the wrong structure (a hot-reload hazard)."""
    path = tmp_path / 'ck.pt'
    _good_checkpoint(path)
    obj = copy.deepcopy(torch.load(path, weights_only=True))
    STRUCTURAL[what](obj)
    bad = tmp_path / 'bad.pt'
    torch.save(obj, bad)
    if what == 'action lacks n':  # numpy inference takes n from the weights: still usable
        assert NumpyPolicy.load(bad, expect_obs_dim=3, expect_actions=15).act(np.zeros(3)) >= 0
    else:
        with pytest.raises(InferenceError) as err:
            NumpyPolicy.load(bad, expect_obs_dim=3, expect_actions=15)
        assert '\n' not in str(err.value)
    try:
        load_checkpoint(bad, expect_obs_dim=3, expect_action={'type': 'discrete', 'n': 15})
    except CheckpointError as exc:
        assert '\n' not in str(exc)


def test_checkpoint_for_another_space_is_refused(tmp_path):
    path = tmp_path / 'ck.pt'
    _good_checkpoint(path, obs_dim=3, n=15)
    with pytest.raises(CheckpointError, match=r'observation dim 3 .*expected 9'):
        load_checkpoint(path, expect_obs_dim=9)
    with pytest.raises(CheckpointError, match=r'Discrete\(15\).*Discrete\(7\)'):
        load_checkpoint(path, expect_action={'type': 'discrete', 'n': 7})
    with pytest.raises(InferenceError, match=r'observation dim 3 .*9'):
        NumpyPolicy.load(path, expect_obs_dim=9)
    with pytest.raises(InferenceError, match=r'15 actions.*7'):
        NumpyPolicy.load(path, expect_actions=7)


def test_zip_with_foreign_member_names_is_refused(tmp_path):
    path = tmp_path / 'foreign.pt'
    with zipfile.ZipFile(path, 'w') as zf:
        zf.writestr('archive/data.pkl', b'\x80\x04K\x01.')
        zf.writestr('archive/version', b'3\n')
    try:
        load_checkpoint(path)
    except CheckpointError as err:
        assert '\n' not in str(err)
    else:  # pragma: no cover
        pytest.fail('a bare int pickle must not pass as a checkpoint')
    assert os.path.exists(path)


def test_running_mean_std_matches_batch_statistics():
    rng = np.random.default_rng(0)
    data = rng.normal(3.0, 2.0, size=(1000, 4))
    rms = RunningMeanStd(4)
    for chunk in np.array_split(data, 7):
        rms.update(chunk)
    np.testing.assert_allclose(rms.mean, data.mean(0), rtol=1e-6)
    np.testing.assert_allclose(rms.var, data.var(0), rtol=1e-3)
    big = np.full(4, 1e6)
    np.testing.assert_allclose(rms.normalize(big), (big - rms.mean) / np.sqrt(rms.var + 1e-8))
    rms.clip = 10.0  # algorithm.obs_clip
    assert np.all(rms.normalize(big) == 10.0)


def test_a_checkpoint_records_the_clip_and_one_without_runs_with_ten():
    rms = RunningMeanStd(2, clip=5.0)
    state = rms.state_dict()
    back = RunningMeanStd(2)
    back.load_state_dict(state)
    assert back.clip == 5.0
    back.load_state_dict(RunningMeanStd(2).state_dict())
    assert back.clip is None
    del state['clip']  # written before the clip was recorded
    back.load_state_dict(state)
    assert back.clip == 10.0


def numpy_forward(obj, obs):
    """Run the documented forward pass, written from state_dict keys only."""
    p = {k: v.double().numpy() for k, v in obj['policy'].items()}
    rms = obj['obs_rms']
    x = np.clip((obs - rms['mean'].numpy()) / np.sqrt(rms['var'].numpy() + 1e-8), -10, 10)
    h = np.tanh(p['net.0.weight'] @ x + p['net.0.bias'])
    h = np.tanh(p['net.2.weight'] @ h + p['net.2.bias'])
    return p['net.4.weight'] @ h + p['net.4.bias']


@pytest.mark.parametrize('discrete', [True, False])
def test_checkpoint_roundtrip_and_documented_forward(tmp_path, discrete):
    space = gymnasium.spaces.Discrete(15) if discrete else gymnasium.spaces.Box(-1, 1, (3,))
    policy = Policy(9, 15 if discrete else 3, discrete)
    rms = RunningMeanStd(9)
    rms.update(np.random.default_rng(1).normal(size=(50, 9)))
    meta = make_meta('X-v0', 9, action_spec_from_space(space), task='obstacle')
    path = tmp_path / 'ck.pt'
    save_checkpoint(path, policy, rms, meta)
    raw = torch.load(path, weights_only=True)
    assert raw['format_version'] == 1
    assert sorted(raw['policy']) == sorted(
        ['net.0.weight', 'net.0.bias', 'net.2.weight', 'net.2.bias', 'net.4.weight',
         'net.4.bias'] + ([] if discrete else ['log_std']))
    obj = load_checkpoint(path, expect_obs_dim=9, expect_action=space, expect_task='obstacle')
    pol2, rms2 = policy_from_checkpoint(obj)
    obs = np.random.default_rng(2).normal(size=9)
    with torch.no_grad():
        ref = pol2.net(torch.as_tensor(rms2.normalize(obs), dtype=torch.float32)).numpy()
    np.testing.assert_allclose(numpy_forward(obj, obs), ref, atol=1e-5)


def test_checkpoint_mismatch_is_refused_with_both_sides(tmp_path):
    policy = Policy(3, 15, True)
    meta = make_meta('X-v0', 3, {'type': 'discrete', 'n': 15, 'table': None})
    path = tmp_path / 'ck.pt'
    save_checkpoint(path, policy, RunningMeanStd(3), meta)
    with pytest.raises(CheckpointError, match=r'observation dim 3 .* expected 9'):
        load_checkpoint(path, expect_obs_dim=9)
    with pytest.raises(CheckpointError, match=r'Discrete\(15\) .* Discrete\(5\)'):
        load_checkpoint(path, expect_action={'type': 'discrete', 'n': 5})
    with pytest.raises(CheckpointError, match=r'Discrete\(15\) .* Box\(dim=2\)'):
        load_checkpoint(path, expect_action=gymnasium.spaces.Box(-1, 1, (2,)))
    (tmp_path / 'junk.pt').write_bytes(b'not a checkpoint')
    with pytest.raises(CheckpointError, match='not a readable'):
        load_checkpoint(tmp_path / 'junk.pt')
    with pytest.raises(CheckpointError, match='no such'):
        load_checkpoint(tmp_path / 'missing.pt')


@pytest.mark.parametrize('clip', [None, 3.0])
def test_the_numpy_policy_applies_the_recorded_clip_and_an_export_keeps_it(tmp_path, clip):
    from logo_agent.core.inference import NumpyPolicy
    layers = [(np.eye(2), np.zeros(2))]
    meta = {'action': {'type': 'box'}}
    policy = NumpyPolicy(layers, 'tanh', np.zeros(2), np.ones(2), meta, obs_clip=clip)
    policy.save_npz(tmp_path / 'p.npz')
    back = NumpyPolicy.from_npz(tmp_path / 'p.npz')
    expected = np.array([20.0, -20.0]) / np.sqrt(1.0 + 1e-8)
    if clip is not None:
        expected = np.clip(expected, -clip, clip)
    np.testing.assert_allclose(back.forward(np.array([20.0, -20.0])), expected)
    old = {'policy': {'net.0.weight': np.eye(2), 'net.0.bias': np.zeros(2)}, 'meta': meta,
           'obs_rms': {'mean': np.zeros(2), 'var': np.ones(2)}}  # no clip recorded
    assert NumpyPolicy.from_checkpoint_dict(old).obs_clip == 10.0
