"""Ray as the engine for many runs, on a real local Ray cluster (2 CPUs, started once here).

* ``logo pipeline --executor ray`` gives the local process pool's runs bit for bit;
* ``logo sweep`` on Ray Tune (Optuna's sampler) trains one run per trial from the
  trainer's per-iteration reports, and a resumed sweep trains nothing twice;
* ``benchmarks/figure1.py run --executor ray`` joins a running cluster (``--address``).
"""
import importlib.util
import json
import os
from pathlib import Path
import subprocess
import sys

from logo_agent.cli import main
from logo_agent.core.checkpoint import load_checkpoint
from logo_agent.core.config import ConfigError
from logo_agent.experiments import pipeline, plan, ray_engine
from logo_agent.training.rundir import read_metrics
import numpy as np
import pytest
import ray
import torch

ROOT = Path(__file__).resolve().parents[3]
# One pytest-xdist worker takes every test here (make test: --dist loadgroup): one Ray start.
pytestmark = pytest.mark.xdist_group('ray')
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
    on_ray = pipeline.run_pipeline(preset, str(tmp_path / 'ray'), executor='ray',
                                   work=str(tmp_path / 'storage'))
    run_ray = tmp_path / 'storage' / 'runs' / 'waypoint' / 'logo' / 'seed0'
    # The same run as the local executor trains it: the job in the pipeline's process pool.
    task = preset.tasks[0]
    behavior = pipeline.behavior_policy(preset, tmp_path / 'storage')
    run_local = tmp_path / 'local' / 'seed0'
    pool, slots = pipeline._executor('local', 1, None)
    with pool:
        done = pool.submit(pipeline._train_job, plan.resolve(task.base),
                           plan.run_overrides(task, 'logo', 0, behavior, None),
                           str(run_local), task.iterations_of('logo'))
        assert done.result() == str(run_local) and slots == 1
    _same_rows(read_metrics(str(run_local)), read_metrics(str(run_ray)))
    _same_weights(run_local / 'checkpoints' / 'latest.pt',
                  run_ray / 'checkpoints' / 'latest.pt')
    assert on_ray['tasks']['waypoint']['logo']['seeds'] == [0]
    assert on_ray['timing']['workers'] == 2   # as many slots as the cluster has CPUs
    assert ray.is_initialized()               # the test's cluster is left running


def test_a_sweep_on_tune_trains_one_run_per_trial_and_resumes(cluster, tmp_path, capsys):
    config = tmp_path / 'sweep.yaml'
    config.write_text(SWEEP)
    args = ['sweep', str(config), '--space', 'algorithm.max_kl=loguniform:0.001:0.1',
            '--space', 'algorithm.gae_lambda=choice:0.9,0.97', '--samples', '1',
            '--storage', str(tmp_path / 'sweeps'), '--name', 'kl']
    assert main(args) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result['trials'] == 1 and result['metric'] == 'eval_return'
    assert set(result['best_config']) == {'algorithm.max_kl', 'algorithm.gae_lambda'}
    runs = sorted((tmp_path / 'sweeps' / 'kl' / 'runs').iterdir())
    assert len(runs) == 1
    for run in runs:
        rows = read_metrics(str(run))
        assert [r['iteration'] for r in rows] == [0.0, 1.0]
    best = read_metrics(result['best_run_dir'])
    assert best[-1]['eval_return'] == pytest.approx(result['best_value'])
    stamps = [os.path.getmtime(run / 'checkpoints' / 'latest.pt') for run in runs]
    assert main(args + ['--resume']) == 0
    again = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert again['trials'] == 1 and again['best_config'] == result['best_config']
    assert stamps == [os.path.getmtime(run / 'checkpoints' / 'latest.pt') for run in runs]
    assert main(args) == 2  # the same name again without --resume: refused in one line
    assert 'pass --resume' in capsys.readouterr().err
    assert read_metrics(result['best_run_dir'])  # (the runs are where the result says)


def test_space_items_become_tune_domains_and_grids_need_the_grid_search():
    space = ray_engine.parse_space(['a.b=grid:0.002,0.05', 'c=choice:1,x', 'd=randint:1:4'])
    assert space['a.b'] == {'grid_search': [0.002, 0.05]}
    assert space['c'].categories == [1, 'x'] and (space['d'].lower, space['d'].upper) == (1, 4)
    assert ray_engine._searcher('grid', space, 'eval_return', 'max', 0, None) is None
    with pytest.raises(ConfigError, match='grid values need --search grid'):
        ray_engine._searcher('optuna', space, 'eval_return', 'max', 0, None)
    with pytest.raises(ConfigError, match='expected KEY=KIND:ARGS'):
        ray_engine.parse_space(['guidance.delta_0=normal:0:1'])


def test_figure1_run_joins_the_cluster_and_trains_as_the_local_run(cluster, tmp_path):
    cmd = [sys.executable, str(ROOT / 'benchmarks' / 'figure1.py'), 'run', 'idp', 'trpo', '0',
           '--iterations', '1', '--set', 'train.batch_size=500', '--set', 'env.num_envs=1',
           '--variant', 'tiny', '--archive', str(tmp_path / 'archive')]
    env = dict(os.environ, OMP_NUM_THREADS='1')
    out = subprocess.run(cmd + ['--runs-dir', str(tmp_path / 'ray'), '--executor', 'ray',
                                '--address', cluster], capture_output=True, text=True,
                         env=env, timeout=240, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    spec = importlib.util.spec_from_file_location('figure1', ROOT / 'benchmarks' / 'figure1.py')
    figure1 = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(figure1)
    figure1.run('idp', 'trpo', 0, str(tmp_path / 'local'), 1, variant='tiny',
                settings=['train.batch_size=500', 'env.num_envs=1'],
                archive=str(tmp_path / 'archive_local'))
    run_local, run_ray = (tmp_path / w / 'idp_tiny' / 'trpo_s0' for w in ('local', 'ray'))
    _same_rows(read_metrics(str(run_local)), read_metrics(str(run_ray)))
    _same_weights(run_local / 'checkpoints' / 'latest.pt',
                  run_ray / 'checkpoints' / 'latest.pt')
    np.testing.assert_equal(len(read_metrics(str(run_ray))), 1)
