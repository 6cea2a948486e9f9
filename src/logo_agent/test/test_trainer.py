"""Trainer, run directory, resume and the ``logo`` CLI."""
import json
import os
import pathlib

from logo_agent.algo.logo import Learner
from logo_agent.cli import main
from logo_agent.core.checkpoint import load_checkpoint
from logo_agent.core.config import AlgoConfig, GuidanceConfig
from logo_agent.core.policies import RunningMeanStd
from logo_agent.training.rundir import METRIC_COLUMNS, read_metrics
import numpy as np
import pytest
import torch


TINY = '''
name: tiny
env: {id: DelayedInvertedDoublePendulum-v5, eval_id: InvertedDoublePendulum-v5, num_envs: 2}
algorithm: {name: logo, hidden: [16, 16]}
# As the MuJoCo configs: the arrays carry no episode ends, so no absorbing states.
guidance: {type: demonstrations, path: DEMOS, demo_obs_columns: 9, delta_0: 0.2,
           absorbing: false}
train: {iterations: 2, batch_size: 200, eval_episodes: 2, progress: false}
'''
# The authors' arrays, where a checkout has them beside it (four levels up); else a stand-in.
OFFICIAL = str(pathlib.Path(__file__).resolve().parents[4] / 'shared' / 'data'
               / 'logo_official_demos' / 'InvertedDoublePendulum.npz')


@pytest.fixture
def tiny_config(tmp_path):
    demos = tmp_path / 'demos.npz'
    if os.path.isfile(OFFICIAL):
        data = np.load(OFFICIAL)
        np.savez(demos, observations=data['observations'], actions=data['actions'])
    else:  # synthetic stand-in with the same layout (11 columns, 1 action)
        rng = np.random.default_rng(0)
        np.savez(demos, observations=rng.normal(size=(100, 11)),
                 actions=rng.normal(size=(100, 1)))
    path = tmp_path / 'tiny.yaml'
    path.write_text(TINY.replace('DEMOS', str(demos)))
    return path


def test_train_run_dir_resume_and_eval(tmp_path, tiny_config, capsys):
    run = tmp_path / 'run'
    assert main(['train', str(tiny_config), '--run-dir', str(run),
                 '--set', 'train.seed=4']) == 0
    for name in ('config.yaml', 'metrics.csv', 'learning_curve.png',
                 'checkpoints/latest.pt', 'checkpoints/best.pt'):
        assert (run / name).is_file(), name
    assert any(f.startswith('events') for f in os.listdir(run / 'tensorboard'))
    rows = read_metrics(str(run))
    assert [int(r['iteration']) for r in rows] == [0, 1]
    assert list(rows[0])[:6] == METRIC_COLUMNS[:6]
    assert rows[-1]['env_steps'] == 400
    ck = load_checkpoint(run / 'checkpoints' / 'latest.pt', expect_obs_dim=9)
    assert ck['meta']['eval_env_id'] == 'InvertedDoublePendulum-v5'
    assert torch.load(run / 'checkpoints' / 'best.pt', weights_only=True)['meta']['env_id']
    # A second train into the same directory is refused; --resume continues it.
    assert main(['train', str(tiny_config), '--run-dir', str(run)]) == 2
    assert 'pass --resume' in capsys.readouterr().err
    assert main(['train', str(run), '--resume', '--set', 'x=1']) == 2
    assert 'x: unknown key' in capsys.readouterr().err
    assert main(['train', str(run), '--resume']) == 0
    rows = read_metrics(str(run))
    assert [int(r['iteration']) for r in rows] == [0, 1]  # already complete: nothing added
    assert main(['train', str(run), '--resume', '--set', 'train.iterations=3']) == 0
    rows = read_metrics(str(run))
    assert [int(r['iteration']) for r in rows] == [0, 1, 2]
    assert rows[-1]['env_steps'] == 600
    capsys.readouterr()
    assert main(['eval', str(run), '--episodes', '2']) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out['env_id'] == 'InvertedDoublePendulum-v5' and out['episodes'] == 2
    assert main(['eval', str(tmp_path / 'nothing')]) == 2
    assert 'no such checkpoint' in capsys.readouterr().err


@pytest.mark.parametrize('interval, draws', [(0.0, 3), (None, 1)])
def test_the_learning_curve_is_redrawn_by_plot_interval_and_always_at_the_end(
        tmp_path, tiny_config, monkeypatch, interval, draws):
    from logo_agent.core.config import load_config
    from logo_agent.training import trainer as trainer_module
    drawn = []
    real_plot = trainer_module.Trainer.plot
    monkeypatch.setattr(trainer_module.Trainer, 'plot',
                        lambda self: (drawn.append(self.iteration), real_plot(self)))
    value = 'null' if interval is None else str(interval)
    cfg = load_config(str(tiny_config), ['train.iterations=3', 'train.tensorboard=false',
                                         f'train.plot_interval={value}'])
    trainer_module.train(cfg, str(tmp_path / 'run'))
    assert len(drawn) == draws and drawn[-1] == 3
    assert (tmp_path / 'run' / 'learning_curve.png').is_file()


def test_cli_reports_bad_config_in_one_line(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('env: {num_envs: 0}\n')
    assert main(['train', str(bad), '--run-dir', str(tmp_path / 'r')]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count('\n') == 0 and 'env.num_envs' in err and 'bad.yaml' in err


@pytest.mark.parametrize('algorithm', ['gail', 'pofd', 'bc', 'bc_trpo', 'trpo'])
def test_baselines_run_on_the_same_machinery(tmp_path, tiny_config, algorithm):
    overrides = [f'algorithm.name={algorithm}', 'train.iterations=1', 'train.tensorboard=false',
                 'train.plot=false']
    if algorithm == 'trpo':
        overrides.append('guidance.type=none')
    assert main(['train', str(tiny_config), '--run-dir', str(tmp_path / algorithm),
                 *[x for o in overrides for x in ('--set', o)]]) == 0
    row = read_metrics(str(tmp_path / algorithm))[-1]
    assert row['env_steps'] == 200
    if algorithm == 'bc':
        assert row['improve_accepted'] != row['improve_accepted']  # NaN: no RL step
    else:
        assert row['improve_accepted'] in (0.0, 1.0)
    if algorithm in ('gail', 'pofd'):
        assert 0.0 <= row['discriminator_accuracy'] <= 1.0


def test_behavior_cloning_fits_demonstrations():

    rng = np.random.default_rng(0)
    obs = rng.normal(size=(300, 4))
    actions = np.tanh(obs[:, :2] @ np.array([[1.0, -0.5], [0.3, 0.8]]))
    learner = Learner(4, 2, False, AlgoConfig(name='bc', hidden=(32, 32)),
                      GuidanceConfig(type='demonstrations', path='x.npz'), RunningMeanStd(4),
                      demonstrations=(obs, actions))
    learner.behavior_cloning(epochs=60, lr=3e-3, batch_size=64)
    x = torch.as_tensor(learner.obs_rms.normalize(obs), dtype=learner.dtype)
    with torch.no_grad():
        pred = learner.policy.mean_action(x).numpy()
    assert np.mean((pred - actions) ** 2) < 0.01


def test_fresh_guidance_batch_collects_with_pi_half_and_counts_steps(tmp_path, tiny_config):
    run = tmp_path / 'fresh'
    assert main(['train', str(tiny_config), '--run-dir', str(run), '--set',
                 'guidance.batch=fresh', '--set', 'train.iterations=1', '--set',
                 'train.tensorboard=false']) == 0
    row = read_metrics(str(run))[-1]
    assert row['env_steps'] == 400  # pi_k's batch + the fresh pi_{k+1/2} batch
    assert row['guide_accepted'] in (0.0, 1.0) and row['guide_kl'] <= 0.2 * 1.0001


TIMES = ('wall_time', 'rollout_time', 'update_time', 'eval_time')


def _same(a, b):
    return (a != a and b != b) or a == b  # NaN == NaN here


def test_workers_and_the_evaluation_worker_give_the_serial_runs_rows_and_checkpoints(
        tmp_path, tiny_config):
    # Serial: envs in this process, evaluation between iterations. Overlapped: two env
    # workers, and iteration k evaluated in the worker while k + 1 collects and updates.
    runs = {}
    for name, workers, eval_worker in (('serial', 0, 'false'), ('overlapped', 2, 'true')):
        run = tmp_path / name
        assert main(['train', str(tiny_config), '--run-dir', str(run), '--set',
                     'algorithm.name=trpo', '--set', 'guidance.type=none', '--set',
                     'train.iterations=4', '--set', 'train.snapshot_every=1', '--set',
                     'train.tensorboard=false', '--set', 'train.plot=false', '--set',
                     f'env.workers={workers}', '--set', f'train.eval_worker={eval_worker}']) == 0
        runs[name] = run
    serial, overlapped = (read_metrics(str(runs[n])) for n in ('serial', 'overlapped'))
    assert [int(r['iteration']) for r in overlapped] == [0, 1, 2, 3]
    assert len({r['eval_return'] for r in serial}) == 4  # the policies evaluate apart
    for a, b in zip(serial, overlapped):
        for key in a:
            if key not in TIMES:
                assert _same(a[key], b[key]), (int(a['iteration']), key, a[key], b[key])
        assert b['eval_time'] > 0
    walls = [r['wall_time'] for r in overlapped]
    assert walls == sorted(walls)
    names = sorted(os.listdir(runs['serial'] / 'checkpoints'))
    assert names == sorted(os.listdir(runs['overlapped'] / 'checkpoints'))
    assert 'iter_0001.pt' in names and 'best.pt' in names
    for name in names:
        a, b = (load_checkpoint(runs[n] / 'checkpoints' / name)
                for n in ('serial', 'overlapped'))
        assert a['meta']['iteration'] == b['meta']['iteration'], name
        assert _same(a['meta']['eval_return'], b['meta']['eval_return']), name
        for key, value in a['policy'].items():
            assert torch.equal(value, b['policy'][key]), (name, key)
        if 'trainer' in a:
            assert a['trainer']['env_steps'] == b['trainer']['env_steps']
            assert torch.equal(a['trainer']['generator'], b['trainer']['generator'])
