"""Minari datasets as demonstrations: written by Minari's own DataCollector, read with ends.

Each test module run writes its datasets into its own MINARI_DATASETS_PATH (a temp dir).
"""
import gymnasium
from logo_agent.cli import main
from logo_agent.core.demos import (
    DemonstrationError, load_demonstration_set, TERMINAL_NONE, TERMINAL_OTHER, TERMINAL_SUCCESS,
    TERMINAL_TRUNCATED,
)
from logo_agent.core.inference import NumpyPolicy
from logo_agent.core.paths import pretrained
import logo_agent.envs  # noqa: F401 - registers the ids
from logo_agent.training.rundir import read_metrics
from minari import DataCollector
import numpy as np
import pytest

WAYPOINT = '''
name: minari_waypoint
env: {id: logo_agent/KinematicWaypoint-v0, kwargs: {reward: sparse}, num_envs: 2,
      task: waypoint}
algorithm: {name: logo, hidden: [16, 16]}
guidance: {type: demonstrations, path: 'minari:logo_agent/waypoint-behavior-v0',
           discriminator_cost: neg_log_b, demo_episodes: reached, absorbing: true}
train: {iterations: 2, batch_size: 400, eval_episodes: 2, progress: false,
        tensorboard: false, plot: false, eval_worker: false}
'''
HOPPER = '''
name: minari_hopper
env: {id: SparseHopper-v5, eval_id: Hopper-v5, num_envs: 2}
algorithm: {name: logo, hidden: [16, 16]}
guidance: {type: demonstrations, path: 'minari:logo_agent/hopper-random-v0',
           projection: [0, 1, 2, 3, 4], absorbing: true}
train: {iterations: 1, batch_size: 200, eval_episodes: 1, progress: false,
        tensorboard: false, plot: false, eval_worker: false}
'''


@pytest.fixture(scope='module')
def datasets(tmp_path_factory):
    """Two local datasets: the shipped waypoint behavior policy, and a random Hopper."""
    root = tmp_path_factory.mktemp('minari')
    patch = pytest.MonkeyPatch()
    patch.setenv('MINARI_DATASETS_PATH', str(root))
    policy = NumpyPolicy.load(pretrained('waypoint_behavior.npz'))
    env = DataCollector(gymnasium.make('logo_agent/KinematicWaypoint-v0'), record_infos=True)
    episodes = []
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        seen, done = [obs], False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
            seen.append(obs)
            done = terminated or truncated
        episodes.append((np.array(seen[:-1]), terminated, info['is_success']))
    env.create_dataset(dataset_id='logo_agent/waypoint-behavior-v0',
                       algorithm_name='the shipped waypoint behavior policy')
    env.close()
    hopper = DataCollector(gymnasium.make('Hopper-v5'))
    hopper.action_space.seed(0)
    for seed in range(3):
        hopper.reset(seed=seed)
        done = False
        while not done:
            _, _, terminated, truncated, _ = hopper.step(hopper.action_space.sample())
            done = terminated or truncated
    hopper.create_dataset(dataset_id='logo_agent/hopper-random-v0', algorithm_name='random')
    hopper.close()
    yield episodes
    patch.undo()


def test_episode_ends_come_back_as_terminals_codes(datasets):
    demos = load_demonstration_set('minari:logo_agent/waypoint-behavior-v0')
    np.testing.assert_array_equal(demos.observations,
                                  np.concatenate([obs for obs, _, _ in datasets]))
    ends = np.cumsum([len(obs) for obs, _, _ in datasets]) - 1
    expected = [TERMINAL_SUCCESS if success else TERMINAL_OTHER if terminated
                else TERMINAL_TRUNCATED for _, terminated, success in datasets]
    np.testing.assert_array_equal(demos.terminals[ends], expected)
    assert (np.delete(demos.terminals, ends) == TERMINAL_NONE).all()
    assert TERMINAL_SUCCESS in expected  # the behavior policy reaches some waypoints
    assert demos.actions.dtype.kind == 'i' and demos.actions.max() < 15
    reached = load_demonstration_set('minari:logo_agent/waypoint-behavior-v0',
                                     episodes='reached')
    assert len(reached.observations) == sum(len(o) for o, _, s in datasets if s)


def test_a_falling_hopper_terminates_into_the_absorbing_state(datasets):
    demos = load_demonstration_set('minari:logo_agent/hopper-random-v0')
    ends = np.flatnonzero(demos.terminals)
    assert len(ends) == 3 and (demos.terminals[ends] == TERMINAL_OTHER).all()
    assert demos.observations.shape[1] == 11 and demos.actions.shape[1] == 3


def test_logo_trains_on_a_minari_dataset(datasets, tmp_path):
    config = tmp_path / 'logo.yaml'
    config.write_text(WAYPOINT)
    assert main(['train', str(config), '--run-dir', str(tmp_path / 'run')]) == 0
    rows = read_metrics(str(tmp_path / 'run'))
    assert len(rows) == 2 and all(np.isfinite(r['cost_mean']) for r in rows)


def test_censored_minari_demonstrations_with_absorbing_states_on_mujoco(datasets, tmp_path):
    config = tmp_path / 'hopper.yaml'
    config.write_text(HOPPER)
    assert main(['train', str(config), '--run-dir', str(tmp_path / 'run')]) == 0
    assert len(read_metrics(str(tmp_path / 'run'))) == 1


def test_a_missing_dataset_is_a_one_line_error(datasets, tmp_path, capsys):
    with pytest.raises(DemonstrationError, match='no readable local Minari dataset'):
        load_demonstration_set('minari:logo_agent/nothing-v0')
    config = tmp_path / 'logo.yaml'
    config.write_text(WAYPOINT.replace('waypoint-behavior-v0', 'nothing-v0'))
    assert main(['train', str(config), '--run-dir', str(tmp_path / 'run')]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('logo train: error: guidance.path: minari:logo_agent/nothing-v0')
    assert '\n' not in err
