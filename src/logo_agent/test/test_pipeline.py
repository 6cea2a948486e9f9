"""``logo pipeline`` machinery on a tiny preset: runs, evaluation, report, and skipping.

One LOGO and one TRPO run of a single 256-step iteration on the PyBullet waypoint task (no
ROS: no demonstrations, no deployment); the real presets are config/pipeline/*.yaml.
"""
import dataclasses
import importlib.util
import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

from logo_agent.core.demos import load_demonstration_set
from logo_agent.core.inference import NumpyPolicy
from logo_agent.experiments import pipeline, plan, report, stats
from logo_agent.experiments.ship import choose_action_selection
from logo_agent.training.rundir import read_metrics
import psutil
import pytest

ROOT = Path(__file__).resolve().parents[3]
_spec = importlib.util.spec_from_file_location(
    'demo_teleop_drive', ROOT / 'src' / 'demo_recorder' / 'test' / 'teleop_drive.py')
teleop = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(teleop)

PRESET = '''
name: {name}
workers: 2
seeds: {seeds}
eval: {{episodes: 2, behavior_episodes: 4, seed: 1000}}
trajectory_waypoints: [[0.3, 1.0]]
deployment: false
tasks:
  waypoint:
    base: experiments/logo_waypoint.yaml
    iterations: {iterations}
    overrides: [train.batch_size=256, env.num_envs=1]
    methods: {methods}
'''
# TRPO trains 2 iterations where the task's budget is 1 (a method's own budget).
TINY = PRESET.format(name='tiny', seeds=[0], iterations=1, methods='[logo, trpo]') + \
    '    method_iterations: {trpo: 2}\n'


@pytest.fixture(scope='module')
def tiny_run(tmp_path_factory):
    root = tmp_path_factory.mktemp('pipeline')
    preset_path = root / 'tiny.yaml'
    preset_path.write_text(TINY)
    preset = pipeline.load_preset(str(preset_path))
    summary = pipeline.run_pipeline(preset, str(root / 'out'))
    return preset, root / 'out', summary


def test_summary_and_report(tiny_run):
    _, out, summary = tiny_run
    data = json.loads((out / 'summary.json').read_text())
    assert data == json.loads(json.dumps(summary, default=str))
    methods = data['tasks']['waypoint']
    assert set(methods) == {'behavior', 'logo', 'trpo'}
    for name, iterations in (('logo', 1), ('trpo', 2)):
        assert methods[name]['seeds'] == [0]
        assert methods[name]['env_steps'] == 256 * iterations
        assert methods[name]['iterations'] == iterations
        assert 0.0 <= methods[name]['success_rate'] <= 1.0
        # Also evaluated with actions drawn from the policy.
        assert 0.0 <= methods[name]['sampled']['success_rate'] <= 1.0
    # The behavior policy (one policy, a binomial interval) has its own episode count.
    assert (methods['behavior']['episodes'], methods['logo']['episodes']) == (4, 2)
    assert data['eval']['behavior_episodes'] == 4
    # The shipped behavior policy reaches most waypoints; evaluated on the same seeds.
    assert methods['behavior']['success_rate'] >= 0.5
    assert methods['behavior']['sampled']['success_rate'] >= 0.5
    # The summary is committed: no absolute path of the checkout that wrote it.
    assert methods['behavior']['policy'] == 'logo_agent/pretrained/waypoint_behavior.npz'

    def strings(x):
        if isinstance(x, dict):
            return [s for v in x.values() for s in strings(v)]
        if isinstance(x, list):
            return [s for v in x for s in strings(v)]
        return [x] if isinstance(x, str) else []
    assert not [s for s in strings(data) if os.path.isabs(s)]
    assert data['behavior_policy']['source'] == 'shipped'
    report = (out / 'REPORT.md').read_text()
    assert '| LOGO (pi_b) | 1 | 256 |' in report and '| TRPO (sparse) | 1 | 512 |' in report
    assert '1 iterations per run, TRPO (sparse) 2 (' in report
    for png in ('learning_curves_waypoint.png', 'trajectories_waypoint.png'):
        assert (out / png).stat().st_size > 1000
    shipped = NumpyPolicy.load(str(out / 'policies' / 'waypoint_logo.npz'))
    logo = methods['logo']
    assert shipped.meta['action_selection'] == choose_action_selection(logo, logo['sampled'])
    assert set(data['trajectories']) == {'waypoint/behavior', 'waypoint/trpo',
                                         'waypoint/logo'}
    # Every target of the task has a verdict; one seed decides none of them.
    targets = [t for t in data['targets'] if t['task'] == 'waypoint']
    assert len(targets) == 5
    assert {t['verdict'] for t in targets} == {'inconclusive'}
    assert all({'name', 'estimate', 'ci', 'threshold', 'n_seeds'} <= set(t) for t in targets)
    seed0 = methods['trpo']['per_seed']['0']   # 2 iterations: reached by 512 or censored there
    assert seed0['steps_to_90'] in (256, 512) and 0.0 <= seed0['auc'] <= 1.0
    assert seed0['steps_to_90_censored'] == (seed0['steps_to_90'] == 512 and not any(
        r['train_success_rate'] >= 0.9 for r in read_metrics(
            str(out / 'work' / 'runs' / 'waypoint' / 'trpo' / 'seed0'))))
    assert '| LOGO (pi_b) success >= 95%, argmax actions |' in report


def test_a_rerun_skips_complete_runs(tiny_run):
    preset, out, summary = tiny_run
    ckpt = out / 'work' / 'runs' / 'waypoint' / 'logo' / 'seed0' / 'checkpoints' / 'latest.pt'
    before = os.path.getmtime(ckpt)
    again = pipeline.run_pipeline(preset, str(out))
    assert os.path.getmtime(ckpt) == before  # not retrained
    assert again['tasks'] == summary['tasks']  # evaluations are cached and deterministic


def test_a_copied_work_directory_keeps_its_evaluations(tiny_run, tmp_path):
    # A preset run in chunks moves its run directories (a commit, a clone, another
    # machine): every file gets a new path and a new time stamp, and must not be evaluated
    # again, at 100 episodes twice per run.
    preset, out, summary = tiny_run
    work = tmp_path / 'work'
    shutil.copytree(out / 'work', work, copy_function=shutil.copyfile)  # new time stamps
    cached = sorted(work.glob('runs/*/*/seed*/pipeline_eval.json'))
    assert cached
    stamps = [p.stat().st_mtime_ns for p in cached]
    again = pipeline.run_pipeline(preset, str(tmp_path / 'out'), work=str(work))
    assert [p.stat().st_mtime_ns for p in cached] == stamps   # read, not redone
    assert again['tasks'] == summary['tasks']


def test_a_moved_run_resumes_with_the_plans_paths(tiny_run, tmp_path):
    # A run stopped mid-way in one checkout resumes in another, where the behavior policy
    # its config.yaml names does not exist: the plan's path is the one that counts.
    preset, out, _ = tiny_run
    task = preset.tasks[0]
    moved = tmp_path / 'work'
    shutil.copytree(out / 'work', moved)
    run = moved / 'runs' / 'waypoint' / 'logo' / 'seed0'
    behavior = pipeline.behavior_policy(preset, moved)
    config = run / 'config.yaml'
    text = config.read_text()
    assert behavior['checkpoint'] in text
    config.write_text(text.replace(behavior['checkpoint'], str(tmp_path / 'gone' / 'pi_b.pt')))
    overrides = plan.run_overrides(task, 'logo', 0, behavior, None)
    pipeline._train_job(plan.resolve(task.base), overrides, str(run), 2)
    assert [r['iteration'] for r in read_metrics(str(run))] == [0.0, 1.0]
    assert str(tmp_path / 'gone') not in config.read_text()


def test_a_bag_of_other_recording_settings_is_recorded_again(tmp_path, monkeypatch):
    # The recording itself (sim node, policy node, recorder) is test_e2e_bags_policy's; here
    # only which bag the pipeline keeps.
    calls = []

    def record(out, task, episodes, seed, policy, world):
        calls.append((task, episodes, world))
        Path(out).mkdir(parents=True)
        return {'episodes': episodes, 'reached': episodes, 'task': task, 'world': world}

    monkeypatch.setattr(pipeline, 'record_demos', record)
    task = plan.TaskPlan(name='obstacle', base='experiments/logo_obstacle.yaml',
                         methods=('logo_demos',), seeds=(0,), method_seeds={}, iterations=1,
                         demo_episodes=3, demo_world='empty')
    behavior = {'npz': {'obstacle': 'pi_b.npz'}}
    bag = pipeline.record_bags(task, behavior, tmp_path)
    assert pipeline.record_bags(task, behavior, tmp_path) == bag
    assert calls == [('obstacle', 3, 'empty')]  # the second call kept the bag
    cylinder = dataclasses.replace(task, demo_world=None)  # the task's own world
    pipeline.record_bags(cylinder, behavior, tmp_path)
    assert calls[-1] == ('obstacle', 3, 'paper_obstacle') and len(calls) == 2
    pipeline.record_bags(dataclasses.replace(cylinder, demo_episodes=4), behavior, tmp_path)
    assert calls[-1] == ('obstacle', 4, 'paper_obstacle')


def test_bad_presets_are_one_line_errors(tmp_path):
    with pytest.raises(pipeline.PipelineError, match='no such preset'):
        pipeline.load_preset('nonexistent')
    bad = tmp_path / 'bad.yaml'
    bad.write_text(TINY.replace('methods: [logo, trpo]', 'methods: [logo, sac]'))
    with pytest.raises(pipeline.PipelineError, match=r'tasks.waypoint.methods: unknown'):
        pipeline.load_preset(str(bad))
    bad.write_text(TINY.replace('{trpo: 2}', '{gail: 2}'))
    with pytest.raises(pipeline.PipelineError, match=r'method_iterations.gail: expected'):
        pipeline.load_preset(str(bad))
    bad.write_text(TINY + '    demo_world: moon\n')
    with pytest.raises(pipeline.PipelineError,
                       match=r"tasks.waypoint.demo_world .*: unknown world 'moon' \(known: "):
        pipeline.load_preset(str(bad))


def test_shipped_presets_load():
    quick = pipeline.load_preset('quick')
    paper = pipeline.load_preset('paper')
    assert {t.name for t in paper.tasks} == {'waypoint', 'obstacle'}
    assert set(paper.tasks[0].methods) == set(plan.METHODS['waypoint'])
    assert set(paper.tasks[1].methods) == set(plan.METHODS['obstacle'])
    # The paper preset's final numbers: >= 10 seeds per method, >= 100 episodes per seed.
    assert all(len(seeds) >= 10 for t in paper.tasks for seeds in
               [t.seeds, *t.method_seeds.values()])
    assert paper.eval_episodes >= 100
    # The quick preset's runs that its targets judge have the seeds to decide them.
    judged = {('waypoint', 'logo'), ('waypoint', 'trpo'), ('obstacle', 'logo')}
    assert all(len(t.method_seeds.get(m, t.seeds)) >= stats.MIN_SEEDS
               for t in quick.tasks for m in t.methods if (t.name, m) in judged)


def test_the_report_counts_what_the_demonstration_methods_read(tmp_path):
    goals = [(1.0, 0.3), (1.9, 1.2), (0.7, 2.4), (-0.5, 1.4), (0.0, 0.3)]
    bag = teleop.write_record_bag(tmp_path / 'bags' / 'waypoint',
                                  teleop.scripted_drive(goals).events, 'mcap')
    preset = pipeline.load_preset('quick')
    demos = report.demonstration_summary(preset, {'waypoint': bag}, tmp_path)
    read = load_demonstration_set(str(bag), task='waypoint')
    entry = demos['waypoint']
    assert entry['bag'] == 'bags/waypoint' and entry['methods'] == ['logo_demos']
    assert entry['samples'] == len(read.actions) and entry['observation_columns'] == 3
    assert entry['at_goal'] == 7  # every hindsight segment ends at its goal
    lines = report._demonstration_lines(demos)
    assert lines[0] == '## Demonstrations' and '| waypoint | `bags/waypoint` |' in lines[-2]


LONG = PRESET.format(name='long', seeds=[0, 1], iterations=500, methods='[trpo]')


def test_a_pipeline_killed_with_sigterm_leaves_no_run_training(tmp_path):
    """Its pool workers, each minutes into a run, die with it rather than train on."""
    (tmp_path / 'long.yaml').write_text(LONG)
    workers: list = []
    proc = subprocess.Popen(
        [sys.executable, '-m', 'logo_agent.cli', 'pipeline', '--preset',
         str(tmp_path / 'long.yaml'), '--out', str(tmp_path / 'out')],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        metrics = [tmp_path / 'out' / 'work' / 'runs' / 'waypoint' / 'trpo' / f'seed{s}' /
                   'metrics.csv' for s in (0, 1)]
        while not all(m.exists() for m in metrics):  # both workers are training
            assert proc.poll() is None and time.monotonic() < deadline, 'no run started'
            time.sleep(0.2)
        workers = psutil.Process(proc.pid).children(recursive=True)
        assert len(workers) >= 2
        proc.send_signal(signal.SIGTERM)
        proc.wait(30)
        _, alive = psutil.wait_procs(workers, timeout=30)
        assert alive == [], [p.cmdline()[:3] for p in alive]
    finally:
        if proc.poll() is None:
            proc.kill()
        for p in workers:
            if p.is_running():
                p.kill()


def test_an_evaluation_goes_before_the_training_runs_still_waiting():
    """Run a finished run's evaluation before the training runs queued earlier.

    The pipeline's job queue with one slot: after the first run trains, its evaluation is
    added, and runs before the two runs that were waiting (first in, first out would run
    it last).
    """
    def queue(jobs, job):
        for name in ('train a', 'train b', 'train c'):
            jobs.add(jobs.TRAIN, (name,), job, name)

    def on_done(jobs, job, key):
        if key == ('train a',):
            jobs.add(jobs.URGENT, ('eval a',), job, 'eval a')

    assert _start_order(queue, on_done) == ['train a', 'eval a', 'train b', 'train c']


def _start_order(queue, on_done):
    """Run the pipeline's job queue with one slot; return the jobs in the order they started.

    ``queue(jobs, job)`` adds the first jobs; ``on_done(jobs, job, key)`` runs as each job
    ends (and may add more). Every job returns its own name, its key's first element.
    """
    import concurrent.futures
    started = []

    def job(name):
        started.append(name)
        return name

    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        jobs = pipeline._Jobs(pool, slots=1)
        queue(jobs, job)
        while jobs.busy():
            for key, future in jobs.finished(timeout=None):
                assert future.result() == key[0]
                on_done(jobs, job, key)
    return started


def test_training_runs_go_longest_first_even_when_added_late():
    """Queue waiting runs by their cost, a run added later (after the bags) included.

    With one slot: a run the deployment waits for (FIRST) goes before the others; of the
    rest, the costliest starts next, whenever it was added; at equal cost the first added
    goes first. The last runs are the short ones, so no core waits for one long run at the
    end.
    """
    def queue(jobs, job):
        for name, cost in (('short', 10.0), ('long', 50.0), ('short 2', 10.0)):
            jobs.add(jobs.TRAIN, (name,), job, name, cost=cost)
        jobs.add(jobs.FIRST, ('deployed',), job, 'deployed', cost=1.0)

    def on_done(jobs, job, key):
        if key == ('long',):
            jobs.add(jobs.TRAIN, ('late, longer',), job, 'late, longer', cost=40.0)

    assert _start_order(queue, on_done) == ['deployed', 'long', 'late, longer', 'short',
                                            'short 2']


def test_a_run_costs_its_iterations_times_its_task_and_method_costs():
    """Order the quick preset's runs as measured: the obstacle runs, then the waypoint ones.

    Among the waypoint runs, LOGO from the bags (the discriminator's steps) costs most.
    """
    preset = plan.load_preset('quick')
    tasks = {t.name: t for t in preset.tasks}
    cost = {(t, m): tasks[t].cost_of(m) for t in tasks for m in tasks[t].methods}
    order = sorted(cost, key=cost.get, reverse=True)
    assert order[0] == ('obstacle', 'logo')
    # (The quick preset runs no obstacle TRPO; at the same budget it would come next.)
    assert max(cost.values()) > tasks['obstacle'].cost_of('trpo') > max(
        c for (t, _), c in cost.items() if t == 'waypoint')
    assert order.index(('waypoint', 'logo_demos')) < order.index(('waypoint', 'logo')) \
        < order.index(('waypoint', 'trpo'))
    assert tasks['waypoint'].cost_of('logo') == 20 * (plan.COLLECT_COST['waypoint']
                                                      + plan.UPDATE_COST['logo'])
