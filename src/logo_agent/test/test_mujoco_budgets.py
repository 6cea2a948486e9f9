"""Every MuJoCo experiment config runs the paper's batch for the authors' iteration count."""
import glob
import os

from logo_agent.core.config import load_config
import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
EXPERIMENTS = os.path.join(ROOT, 'config', 'experiments')
# Batch: paper, table "Hyperparameters". Iterations: the paper gives none; the authors' code
# runs max_iter_num = 1500 (its default: Hopper, Walker2d), 2500 (HalfCheetah), 40 (IDP).
BUDGET = {'hopper': (20000, 1500), 'halfcheetah': (20000, 2500),
          'walker2d': (20000, 1500), 'idp': (5000, 40)}
ALGORITHMS = ('logo', 'logo_censored', 'trpo', 'expert_trpo', 'bc', 'bc_trpo', 'dapg', 'gail',
              'gail_censored', 'pofd', 'pofd_censored')


@pytest.mark.parametrize('env', sorted(BUDGET))
def test_every_algorithm_of_every_task_has_the_paper_budget(env):
    batch, iterations = BUDGET[env]
    for algo in ALGORITHMS:
        cfg = load_config(os.path.join(EXPERIMENTS, f'mujoco_{env}_{algo}.yaml'))
        assert (cfg.train.batch_size, cfg.train.iterations) == (batch, iterations), algo
    for path in glob.glob(os.path.join(EXPERIMENTS, f'mujoco_{env}_*.yaml')):
        cfg = load_config(path)
        assert cfg.train.batch_size == batch, path


@pytest.mark.parametrize('env', sorted(BUDGET))
def test_dapg_configs_use_full_state_demonstrations_and_the_dapg_weights(env):
    cfg = load_config(os.path.join(EXPERIMENTS, f'mujoco_{env}_dapg.yaml'))
    assert cfg.algorithm.name == 'dapg' and cfg.guidance.projection is None
    assert (cfg.algorithm.dapg_lambda_0, cfg.algorithm.dapg_lambda_1) == (0.01, 0.95)
