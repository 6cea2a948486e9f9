"""Every shipped experiment, and every pipeline run, resolves to its frozen config.

``data/resolved_experiments.json`` holds ``to_dict(load_config(path))`` of every
``config/experiments/*.yaml`` and ``data/resolved_pipeline_runs.json`` the config of each
method of the ``quick`` and ``paper`` presets (first seed, with the bags at ``/bags/demos``
and pi_b at ``/behavior/policy.pt``), both taken before the experiment files were collapsed
onto ``base:`` files. A reorganisation of the YAML files (a new base, a moved key) must leave
every resolved config as it was; a change of a value is a change of these files too, made on
purpose.

Guidance paths are stored relative to config/experiments/ (pipeline runs: ``CONFIG/...``,
relative to config/), so the files hold wherever the checkout lies.
"""
import json
import os
from pathlib import Path
from typing import Any, Dict

from logo_agent.core.config import ConfigError, load_config, to_dict
from logo_agent.experiments import plan
import pytest

DATA = Path(__file__).resolve().parent / 'data'
EXPERIMENTS_DIR = plan.config_root() / 'experiments'
FROZEN_EXPERIMENTS: Dict[str, Any] = json.loads(
    (DATA / 'resolved_experiments.json').read_text(encoding='utf-8'))
FROZEN_RUNS: Dict[str, Any] = json.loads(
    (DATA / 'resolved_pipeline_runs.json').read_text(encoding='utf-8'))
BEHAVIOR = {'checkpoint': '/behavior/policy.pt'}
BAGS = Path('/bags/demos')


def experiment_dict(path: Path) -> Dict[str, Any]:
    """Return the resolved config of ``path``, its guidance paths relative to experiments/."""
    data = to_dict(load_config(str(path)))
    for key in ('checkpoint', 'path'):
        value = data['guidance'][key]
        if isinstance(value, str) and os.path.isabs(value):
            data['guidance'][key] = os.path.relpath(value, EXPERIMENTS_DIR)
    return data


def run_dict(preset_name: str, task_name: str, method: str) -> Dict[str, Any]:
    """Return the resolved config of the first seed's run of ``method`` in a preset's task."""
    preset = plan.load_preset(preset_name)
    task = next(t for t in preset.tasks if t.name == task_name)
    seed = task.method_seeds.get(method, task.seeds)[0]
    data = to_dict(load_config(plan.resolve(task.base),
                               plan.run_overrides(task, method, seed, BEHAVIOR, BAGS)))
    root = str(plan.config_root())
    for key in ('checkpoint', 'path'):
        value = data['guidance'][key]
        if isinstance(value, str) and value.startswith(root + os.sep):
            data['guidance'][key] = 'CONFIG/' + value[len(root) + 1:]
    return data


def test_every_frozen_experiment_is_still_shipped():
    shipped = {p.name for p in EXPERIMENTS_DIR.glob('*.yaml')}
    assert set(FROZEN_EXPERIMENTS) <= shipped


@pytest.mark.parametrize('name', sorted(FROZEN_EXPERIMENTS))
def test_a_shipped_experiment_resolves_to_its_frozen_config(name):
    assert experiment_dict(EXPERIMENTS_DIR / name) == FROZEN_EXPERIMENTS[name]


@pytest.mark.parametrize('key', sorted(FROZEN_RUNS))
def test_a_pipeline_run_resolves_to_its_frozen_config(key):
    assert run_dict(*key.split('/')) == FROZEN_RUNS[key]


#: What run_overrides sets on every run of the pipeline, whatever its method: the run's name
#: and seed, and how it evaluates and plots (once, at its end).
RUN_KEYS = (('name',), ('train', 'seed'), ('train', 'eval_every'), ('train', 'eval_worker'),
            ('train', 'plot_interval'), ('algorithm', 'overlap_value_fits'))


def without_run_keys(data: Dict[str, Any]) -> Dict[str, Any]:
    data = json.loads(json.dumps(data))
    for path in RUN_KEYS:
        node = data
        for part in path[:-1]:
            node = node[part]
        node.pop(path[-1])
    return data


@pytest.mark.parametrize('task', ['waypoint', 'obstacle'])
def test_a_bag_recipe_resolves_to_the_paper_pipelines_logo_demos_run(task):
    """``logo train logo_TASK_demos.yaml --set guidance.path=BAG`` trains as the pipeline does."""
    recipe = EXPERIMENTS_DIR / f'logo_{task}_demos.yaml'
    mine = to_dict(load_config(str(recipe), [f'guidance.path={BAGS}']))
    assert mine['guidance']['type'] == 'demonstrations' and mine['guidance']['checkpoint'] is None
    assert without_run_keys(mine) == without_run_keys(run_dict('paper', task, 'logo_demos'))


def test_the_bag_recipes_carry_the_settings_bags_need():
    waypoint = load_config(str(EXPERIMENTS_DIR / 'logo_waypoint_demos.yaml'),
                           [f'guidance.path={BAGS}'])
    obstacle = load_config(str(EXPERIMENTS_DIR / 'logo_obstacle_demos.yaml'),
                           [f'guidance.path={BAGS}'])
    assert waypoint.train.iterations == 120 and obstacle.guidance.k_delta == 30
    assert waypoint.guidance.path == obstacle.guidance.path == str(BAGS)


def test_a_bag_recipe_without_a_bag_says_how_to_give_one():
    with pytest.raises(ConfigError) as err:
        load_config(str(EXPERIMENTS_DIR / 'logo_waypoint_demos.yaml'))
    assert 'guidance.path: is required' in str(err.value)
    assert '--set guidance.path=' in str(err.value) and '\n' not in str(err.value)
