"""Ray as the engine for many runs, on a real local Ray cluster (2 CPUs, started once here).

* ``logo pipeline --executor ray`` gives the local process pool's runs bit for bit;
* ``logo sweep`` on Ray Tune (Optuna's sampler, or a grid) trains one run per trial from
  the trainer's per-iteration reports, and a resumed sweep trains nothing twice;
* ``benchmarks/figure1.py run --executor ray`` joins a running cluster (``--address``).
"""
import json
import os
from pathlib import Path
import subprocess
import sys

from logo_agent.cli import main
from logo_agent.core.checkpoint import load_checkpoint
from logo_agent.experiments import pipeline
from logo_agent.training.rundir import read_metrics
import numpy as np
import pytest
import ray
import torch
import yaml

ROOT = Path(__file__).resolve().parents[3]
PRESET = '''
name: tiny_ray
workers: 2
seeds: [0]
eval: {episodes: 1, seed: 1000}
trajectory_waypoints: [[0.3, 1.0]]
deployment: false
tasks:
  waypoint:
    base: experiments/logo_waypoint.yaml
    iterations: 1
    overrides: [train.batch_size=256, env.num_envs=1]
    methods: [logo]
'''
SWEEP = '''
name: tiny_sweep
env: {id: logo_agent/KinematicWaypoint-v0, kwargs: {reward: dense}, num_envs: 1,
      task: waypoint}
algorithm: {name: trpo, hidden: [16, 16]}
train: {iterations: 2, batch_size: 128, eval_episodes: 1, progress: false,
        tensorboard: false, plot: false, eval_worker: false}
'''


@pytest.fixture(scope='module')
def cluster():
    """One local Ray cluster of 2 CPUs for the module, every port on loopback."""
    os.environ.setdefault('RAY_USAGE_STATS_ENABLED', '0')
    os.environ.setdefault('RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER', '0')
    ray.init(num_cpus=2, include_dashboard=False, configure_logging=False,
             log_to_driver=False)
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


def _same_rows(a, b):
    """metrics.csv rows equal in every column but the time ones."""
    assert len(a) == len(b) > 0
    for x, y in zip(a, b):
        keys = [k for k in x if 'time' not in k]
        assert [x[k] for k in keys] == pytest.approx([y[k] for k in keys], rel=0, abs=0,
                                                     nan_ok=True)


def _same_weights(a: Path, b: Path):
    pa, pb = load_checkpoint(str(a))['policy'], load_checkpoint(str(b))['policy']
    assert pa.keys() == pb.keys()
    assert all(torch.equal(pa[k], pb[k]) for k in pa)


def test_the_pipeline_on_ray_gives_the_process_pools_runs_bit_for_bit(cluster, tmp_path):
    preset_path = tmp_path / 'tiny.yaml'
    preset_path.write_text(PRESET)
    preset = pipeline.load_preset(str(preset_path))
    local = pipeline.run_pipeline(preset, str(tmp_path / 'local'))
    on_ray = pipeline.run_pipeline(preset, str(tmp_path / 'ray'), executor='ray',
                                   work=str(tmp_path / 'storage'))
    for method in ('logo',):
        run_local = tmp_path / 'local' / 'work' / 'runs' / 'waypoint' / method / 'seed0'
        run_ray = tmp_path / 'storage' / 'runs' / 'waypoint' / method / 'seed0'
        _same_rows(read_metrics(str(run_local)), read_metrics(str(run_ray)))
        _same_weights(run_local / 'checkpoints' / 'latest.pt',
                      run_ray / 'checkpoints' / 'latest.pt')
        a, b = local['tasks']['waypoint'][method], on_ray['tasks']['waypoint'][method]
        assert a['success_rate'] == b['success_rate'] and a['sampled'] == b['sampled']
    assert on_ray['timing']['workers'] == 2   # the cluster's CPUs
    assert ray.is_initialized()               # the test's cluster is left running


def test_a_sweep_on_tune_trains_one_run_per_trial_and_resumes(cluster, tmp_path, capsys):
    config = tmp_path / 'sweep.yaml'
    config.write_text(SWEEP)
    args = ['sweep', str(config), '--space', 'algorithm.max_kl=loguniform:0.001:0.1',
            '--space', 'algorithm.gae_lambda=choice:0.9,0.97', '--samples', '2',
            '--storage', str(tmp_path / 'sweeps'), '--name', 'kl']
    assert main(args) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result['trials'] == 2 and result['metric'] == 'eval_return'
    assert set(result['best_config']) == {'algorithm.max_kl', 'algorithm.gae_lambda'}
    runs = sorted((tmp_path / 'sweeps' / 'kl' / 'runs').iterdir())
    assert len(runs) == 2
    for run in runs:
        rows = read_metrics(str(run))
        assert [r['iteration'] for r in rows] == [0.0, 1.0]
    best = read_metrics(result['best_run_dir'])
    assert best[-1]['eval_return'] == pytest.approx(result['best_value'])
    stamps = [os.path.getmtime(run / 'checkpoints' / 'latest.pt') for run in runs]
    assert main(args + ['--resume']) == 0
    again = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert again['trials'] == 2 and again['best_config'] == result['best_config']
    assert stamps == [os.path.getmtime(run / 'checkpoints' / 'latest.pt') for run in runs]
    assert main(args) == 2  # the same name again without --resume: refused in one line
    assert 'pass --resume' in capsys.readouterr().err


def test_a_grid_sweep_tries_every_value(cluster, tmp_path, capsys):
    config = tmp_path / 'sweep.yaml'
    config.write_text(SWEEP)
    assert main(['sweep', str(config), '--space', 'algorithm.max_kl=grid:0.002,0.05',
                 '--search', 'grid', '--samples', '1', '--storage', str(tmp_path / 's'),
                 '--name', 'grid']) == 0
    capsys.readouterr()
    runs = (tmp_path / 's' / 'grid' / 'runs').iterdir()
    kls = sorted(float(yaml.safe_load((run / 'config.yaml').read_text())['algorithm']['max_kl'])
                 for run in runs)
    assert kls == [0.002, 0.05]


def test_figure1_run_joins_the_cluster_and_trains_as_the_local_run(cluster, tmp_path):
    cmd = [sys.executable, str(ROOT / 'benchmarks' / 'figure1.py'), 'run', 'idp', 'trpo', '0',
           '--iterations', '1', '--set', 'train.batch_size=500', '--set', 'env.num_envs=1',
           '--variant', 'tiny', '--archive', str(tmp_path / 'archive')]
    env = dict(os.environ, OMP_NUM_THREADS='1')
    for where, extra in (('local', []), ('ray', ['--executor', 'ray', '--address', cluster])):
        out = subprocess.run(cmd + ['--runs-dir', str(tmp_path / where)] + extra,
                             capture_output=True, text=True, env=env, timeout=240, cwd=tmp_path)
        assert out.returncode == 0, out.stderr[-2000:]
    run_local, run_ray = (tmp_path / w / 'idp_tiny' / 'trpo_s0' for w in ('local', 'ray'))
    _same_rows(read_metrics(str(run_local)), read_metrics(str(run_ray)))
    _same_weights(run_local / 'checkpoints' / 'latest.pt',
                  run_ray / 'checkpoints' / 'latest.pt')
    np.testing.assert_equal(len(read_metrics(str(run_ray))), 1)
