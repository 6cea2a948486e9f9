"""The numpy forward pass agrees with the torch policy, and runs without torch."""
import os
import subprocess
import sys

from logo_agent.core.checkpoint import make_meta, save_checkpoint
from logo_agent.core.inference import export_npz, InferenceError, NumpyPolicy
from logo_agent.core.policies import Policy, RunningMeanStd
from logo_agent.tasks import load_task_config
import numpy as np
import pytest
import torch


def _random_checkpoint(path, discrete=True, obs_dim=9, seed=0):
    torch.manual_seed(seed)
    cfg = load_task_config('obstacle')
    n = 15 if discrete else 2
    policy = Policy(obs_dim, n, discrete)
    with torch.no_grad():  # the default init has a tiny last layer: make outputs distinct
        for p in policy.parameters():
            p.add_(0.3 * torch.randn_like(p))
    rms = RunningMeanStd(obs_dim)
    rng = np.random.default_rng(seed)
    rms.update(rng.normal(2.0, 3.0, size=(500, obs_dim)))
    if discrete:
        action = {'type': 'discrete', 'n': 15, 'table': cfg.action_table.tolist()}
    else:
        action = {'type': 'box', 'low': [-0.22, -2.84], 'high': [0.22, 2.84]}
    meta = make_meta('logo_agent/BulletObstacle-v0', obs_dim, action, task='obstacle',
                     obs_names=cfg.observation_names)
    save_checkpoint(path, policy, rms, meta)
    return policy, rms


@pytest.mark.parametrize('discrete', [True, False])
def test_numpy_matches_torch(tmp_path, discrete):
    ckpt = tmp_path / 'best.pt'
    policy, rms = _random_checkpoint(ckpt, discrete)
    obs = np.random.default_rng(1).normal(2.0, 5.0, size=(1000, 9))
    obs[:5] *= 100.0  # exercise the clip at +-10
    with torch.no_grad():
        expected = policy.net(torch.as_tensor(rms.normalize(obs), dtype=torch.float32)).numpy()
        expected_act = policy.mean_action(
            torch.as_tensor(rms.normalize(obs), dtype=torch.float32)).numpy()
    export_npz(ckpt, tmp_path / 'p.npz')
    for npol in (NumpyPolicy.load(ckpt), NumpyPolicy.load(tmp_path / 'p.npz')):
        np.testing.assert_allclose(npol.forward(obs), expected, rtol=1e-5, atol=1e-5)
        # One observation at a time (the node's path) gives the batch's answer.
        single = np.array([npol.act(o) for o in obs[:50]])
        np.testing.assert_allclose(single, expected_act[:50], rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(npol.act(obs), expected_act, rtol=1e-5, atol=1e-5)
        assert npol.obs_dim == 9 and npol.task == 'obstacle' and npol.discrete == discrete
    if discrete:
        cmd = npol.command(obs[0])
        assert cmd.shape == (2,) and abs(cmd[0]) <= 0.22 and abs(cmd[1]) <= 2.84


def test_mismatch_is_refused_with_both_sides(tmp_path):
    ckpt = tmp_path / 'best.pt'
    _random_checkpoint(ckpt)
    with pytest.raises(InferenceError, match='dim 9 does not match the task observation dim 3'):
        NumpyPolicy.load(ckpt, expect_obs_dim=3)
    with pytest.raises(InferenceError, match=r"task 'obstacle' does not match .*'waypoint'"):
        NumpyPolicy.load(ckpt, expect_task='waypoint')
    with pytest.raises(InferenceError, match='no such'):
        NumpyPolicy.load(tmp_path / 'missing.npz')
    bad = tmp_path / 'bad.npz'
    bad.write_bytes(b'not a zip')
    with pytest.raises(InferenceError, match='not a readable'):
        NumpyPolicy.load(bad)


def test_npz_inference_runs_without_torch(tmp_path):
    ckpt = tmp_path / 'best.pt'
    policy, rms = _random_checkpoint(ckpt)
    export_npz(ckpt, tmp_path / 'p.npz')
    obs = np.linspace(-1, 1, 9)
    with torch.no_grad():
        want = int(policy.mean_action(torch.as_tensor(rms.normalize(obs),
                                                      dtype=torch.float32)))
    # A fresh interpreter where importing torch fails: the .npz path must still work.
    code = (
        'import sys; sys.modules["torch"] = None\n'
        'import numpy as np\n'
        'from logo_agent.core.inference import NumpyPolicy\n'
        f'p = NumpyPolicy.load({str(tmp_path / "p.npz")!r}, expect_obs_dim=9)\n'
        'print(p.act(np.linspace(-1, 1, 9)))\n'
    )
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         env=dict(os.environ), timeout=60)
    assert out.returncode == 0, out.stderr
    assert int(out.stdout.strip()) == want


def test_sampling_follows_the_softmax(tmp_path):
    ckpt = tmp_path / 'best.pt'
    policy, rms = _random_checkpoint(ckpt)
    npol = NumpyPolicy.load(ckpt)
    obs = np.full(9, 0.5)
    with torch.no_grad():
        probs = torch.softmax(policy.net(torch.as_tensor(rms.normalize(obs),
                                                         dtype=torch.float32)), -1).numpy()
    rng = np.random.default_rng(0)
    draws = np.array([npol.sample(obs, rng) for _ in range(20000)])
    freq = np.bincount(draws, minlength=15) / len(draws)
    np.testing.assert_allclose(freq, probs, atol=0.015)
    # Seeded: the same generator state gives the same commands.
    a = [npol.command(obs, rng=np.random.default_rng(5)) for _ in range(3)]
    assert all(np.array_equal(a[0], c) for c in a)


def test_a_policy_trained_in_another_task_geometry_is_refused_in_one_line(tmp_path):
    from logo_agent.core.paths import PRETRAINED_DIR
    paper = load_task_config('waypoint')
    ahead = load_task_config('waypoint', {'start_pose': [0.0, 0.0, 1.5707963267948966]})
    path = str(PRETRAINED_DIR / 'waypoint_behavior.npz')
    policy = NumpyPolicy.load(path, expect_task='waypoint', expect_frame=paper.frame)
    assert policy.task_frame == paper.frame   # the trainer recorded the geometry
    with pytest.raises(InferenceError) as info:
        NumpyPolicy.load(path, expect_task='waypoint', expect_frame=ahead.frame)
    message = str(info.value)
    assert '\n' not in message and 'task.start_pose [0.0, 0.0, 0.0]' in message
    assert 'use a policy trained for this geometry' in message
    # A policy that records no geometry was trained facing +y, as every policy was before
    # checkpoints recorded it.
    legacy = tmp_path / 'legacy.npz'
    policy.with_meta(task_frame=None).save_npz(str(legacy))
    NumpyPolicy.load(str(legacy), expect_task='waypoint', expect_frame=ahead.frame)
    with pytest.raises(InferenceError, match='trained with task.start_pose'):
        NumpyPolicy.load(str(legacy), expect_task='waypoint', expect_frame=paper.frame)
