"""benchmarks/figure1.py keeps each run's evaluation curve beside the results.

The Figure 1 runs take hours and resume across sessions on machines that can be replaced, so a
lost run directory must not lose what it measured, and a run restarted from scratch in a fresh
directory must not overwrite a longer curve with its first few points.
"""
import csv
import importlib.util
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _figure1():
    spec = importlib.util.spec_from_file_location('figure1', ROOT / 'benchmarks' / 'figure1.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _write_metrics(run_dir: Path, evals) -> None:
    run_dir.mkdir(parents=True)
    with open(run_dir / 'metrics.csv', 'w', newline='', encoding='utf-8') as f:
        w = csv.writer(f)
        w.writerow(['iteration', 'env_steps', 'train_return', 'eval_return', 'delta_k'])
        for i, value in enumerate(evals):
            w.writerow([i, 1000 * (i + 1), 0.5 * i, '' if value is None else value, 0.01])


def test_a_run_whose_directory_is_gone_is_read_from_the_archive(tmp_path):
    figure1 = _figure1()
    runs, archive = tmp_path / 'runs', tmp_path / 'archive'
    _write_metrics(runs / 'hopper' / 'logo_s1', [10.0, None, 30.0])
    assert figure1.load_runs(str(runs), 'hopper', str(archive)) == {
        'logo': {1: [(1000, 10.0), (3000, 30.0)]}}
    (runs / 'hopper' / 'logo_s1' / 'metrics.csv').unlink()
    assert figure1.load_runs(str(runs), 'hopper', str(archive)) == {
        'logo': {1: [(1000, 10.0), (3000, 30.0)]}}


def test_a_restarted_run_does_not_shorten_its_archived_curve(tmp_path):
    figure1 = _figure1()
    archive = tmp_path / 'archive'
    _write_metrics(tmp_path / 'first', [1.0, 2.0, 3.0])
    path = figure1.archive_run(str(tmp_path / 'first'), 'idp', 'trpo_s0', str(archive))
    _write_metrics(tmp_path / 'restart', [9.0])
    assert figure1.archive_run(str(tmp_path / 'restart'), 'idp', 'trpo_s0', str(archive)) == path
    assert figure1.read_archived(path) == [(1000, 1.0), (2000, 2.0), (3000, 3.0)]
    _write_metrics(tmp_path / 'longer', [1.0, 2.0, 3.0, 4.0])
    figure1.archive_run(str(tmp_path / 'longer'), 'idp', 'trpo_s0', str(archive))
    assert figure1.read_archived(path)[-1] == (4000, 4.0)
    assert os.path.basename(path) == 'trpo_s0.csv'


def test_the_summary_table_comes_from_archived_curves_alone(tmp_path):
    figure1 = _figure1()
    archive = tmp_path / 'archive'
    for name, evals in (('expert_trpo_s0', [100.0, 200.0]), ('logo_s0', [50.0, 180.0]),
                        ('trpo_s0', [10.0, 20.0])):
        _write_metrics(tmp_path / name, evals)
        figure1.archive_run(str(tmp_path / name), 'walker2d', name, str(archive))
    out = tmp_path / 'out'
    out.mkdir()
    assert figure1.summary(str(tmp_path / 'no_runs'), str(out), str(archive)) == 0
    with open(out / 'figure1.csv', encoding='utf-8') as f:
        rows = {r['method']: r for r in csv.DictReader(f)}
    assert float(rows['logo']['pct_expert']) == 90.0
    assert float(rows['trpo']['pct_expert']) == 10.0
    # One seed: its IQM is its return, with no interval.
    assert float(rows['logo']['iqm_at_equal_steps']) == 180.0
    assert rows['logo']['ci_low'] == 'nan'
    assert '| walker2d | logo | 1 | 2,000 / 2,000 | 180 ± 0 | 180 |' in (
        out / 'figure1_table.md').read_text()


def test_a_resumed_run_goes_on_with_the_settings_it_started_with(tmp_path, monkeypatch):
    """A config changed between chunks (here its dtype) must not change a run already going.

    A fresh run takes the config file's settings; one with checkpoints/latest.pt takes its own
    config.yaml, with the new iteration budget.
    """
    from logo_agent.core.config import load_config
    from logo_agent.training.rundir import RunDir
    figure1 = _figure1()
    config = ROOT / 'config' / 'experiments' / 'mujoco_idp_trpo.yaml'
    current = load_config(str(config)).algorithm.dtype
    older = 'float64' if current == 'float32' else 'float32'
    trained = []
    monkeypatch.setattr(figure1, 'train', lambda cfg, run_dir, resume: trained.append(
        (cfg, resume)))
    monkeypatch.setattr(figure1, 'archive_run', lambda *args: None)
    runs = tmp_path / 'runs'
    going = runs / 'idp' / 'trpo_s0'
    (going / 'checkpoints').mkdir(parents=True)
    started = load_config(str(config), [f'algorithm.dtype={older}', 'train.iterations=3'])
    RunDir(str(going)).write_config(started)
    (going / 'checkpoints' / 'latest.pt').write_bytes(b'')
    figure1.run('idp', 'trpo', 0, str(runs), iterations=7)
    figure1.run('idp', 'trpo', 1, str(runs), iterations=7)
    (cfg0, resume0), (cfg1, resume1) = trained
    assert resume0 and cfg0.algorithm.dtype == older and cfg0.train.iterations == 7
    assert not resume1 and cfg1.algorithm.dtype == current and cfg1.train.iterations == 7


def test_a_variant_trains_with_its_settings_apart_from_the_table(tmp_path, monkeypatch):
    """``--variant fast --set ...``: its own folders for runs, curves and table files."""
    figure1 = _figure1()
    trained, archived = [], []
    monkeypatch.setattr(figure1, 'train', lambda cfg, run_dir, resume: trained.append(
        (cfg, run_dir)))
    monkeypatch.setattr(figure1, 'archive_run', lambda run_dir, folder, name, archive:
                        archived.append((folder, name, archive)))
    runs = tmp_path / 'runs'
    figure1.run('idp', 'trpo', 2, str(runs), iterations=3, variant='fast',
                settings=['algorithm.dtype=float32', 'algorithm.direction_dtype=float64'])
    (cfg, run_dir), = trained
    assert run_dir == str(runs / 'idp_fast' / 'trpo_s2')
    assert (cfg.algorithm.dtype, cfg.algorithm.direction_dtype) == ('float32', 'float64')
    assert archived == [('idp_fast', 'trpo_s2', figure1.ARCHIVE)]

    figure1 = _figure1()
    archive = tmp_path / 'archive'
    for folder, evals in (('idp', [100.0, 200.0]), ('idp_fast', [100.0, 150.0])):
        for name in ('expert_trpo_s0', 'logo_s0'):
            _write_metrics(tmp_path / folder / name, evals)
            figure1.archive_run(str(tmp_path / folder / name), folder, name, str(archive))
    out = tmp_path / 'out'
    out.mkdir()
    assert figure1.summary(str(tmp_path / 'no_runs'), str(out), str(archive), 'fast') == 0
    assert sorted(os.listdir(out)) == ['figure1_fast.csv', 'figure1_fast_table.md',
                                       'figure1_idp_fast.png', 'figure1_idp_fast_curves.csv']
    with open(out / 'figure1_fast.csv', encoding='utf-8') as f:
        assert {r['method']: float(r['return_at_equal_steps'])
                for r in csv.DictReader(f)} == {'logo': 150.0, 'expert_trpo': 150.0}
